"""The schemes of Lukyanov & Vuik (2017): ``scalar`` (25), ``split`` (29)-(32), ``tensor`` (31)-(32).

Prescribed-flux particles get the corrected-gradient flux rows of
:mod:`resim.meshless.schemes.gradient_rows` in all three.
"""

import numpy as np

from ..pair_geometry import pair_geometry
from ..sparsity import one_ring_pattern, two_ring_pattern
from .base import Scheme
from .brookshaw import add_brookshaw
from .gradient_product import add_gradient_product
from .gradient_rows import set_gradient_rows


class PaperScheme(Scheme):
    """Shared fill logic: a spherical (Brookshaw) part, a gradient-product part, flux rows."""

    def __init__(self, cloud, pattern):
        super().__init__(cloud, pattern)
        self.geometry = pair_geometry(cloud)
        self.fallback = self.geometry.singular

    def _spherical(self, tensor):
        """Scalar coefficient for the Brookshaw part, or None."""
        return None

    def _product_tensor(self, tensor):
        """Tensor for the gradient-product part, or None."""
        return None

    def fill(self, tensor, boundary):
        data = np.zeros(self.nnz)
        c, g = self.cloud, self.geometry
        scalar = self._spherical(tensor)
        if scalar is not None:
            add_brookshaw(c.neighbour_offsets, c.neighbour_indices, g.brookshaw, g.gradient,
                          g.kernel_sum, g.trace_factor, scalar, c.interface,
                          self.pair_position, self.diagonal_position, data)
        product = self._product_tensor(tensor)
        if product is not None:
            add_gradient_product(c.neighbour_offsets, c.neighbour_indices, g.gradient,
                                 g.gradient_sum, product, self.indptr, self.indices, data)
        if boundary.rows.size:
            set_gradient_rows(boundary.rows, boundary.normals, boundary.area_per_volume,
                              c.neighbour_offsets, c.neighbour_indices, g.gradient,
                              g.gradient_sum, tensor, self.indptr, self.pair_position,
                              self.diagonal_position, data)
        return data


class ScalarScheme(PaperScheme):
    """Eq. (25): isotropic, possibly discontinuous coefficient m I with harmonic pair means (24)."""

    name = "scalar"
    stencil = "one-ring"
    isotropic_only = True

    def __init__(self, cloud):
        super().__init__(cloud, one_ring_pattern(cloud))

    def _spherical(self, tensor):
        return np.ascontiguousarray(tensor[:, 0, 0])


class SplitScheme(PaperScheme):
    """Eqs. (26)-(32): spherical part tr(M)/n by (29)-(30), deviatoric part by (31)-(32)."""

    name = "split"
    stencil = "two-ring"

    def __init__(self, cloud):
        super().__init__(cloud, two_ring_pattern(cloud))

    def _spherical(self, tensor):
        return np.ascontiguousarray(np.trace(tensor, axis1=1, axis2=2) / tensor.shape[1])

    def _product_tensor(self, tensor):
        d = tensor.shape[1]
        deviatoric = tensor - self._spherical(tensor)[:, None, None] * np.eye(d)
        return None if not np.any(deviatoric) else np.ascontiguousarray(deviatoric)


class TensorScheme(PaperScheme):
    """Eqs. (31)-(32) applied to the full coefficient tensor (Remark 3)."""

    name = "tensor"
    stencil = "two-ring"
    amg_friendly = False

    def __init__(self, cloud):
        super().__init__(cloud, two_ring_pattern(cloud))

    def _product_tensor(self, tensor):
        return np.ascontiguousarray(tensor)
