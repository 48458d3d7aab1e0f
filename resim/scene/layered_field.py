"""A property field of horizontal layers: ``{type = "layers", thickness = [...], values =
[...], kv_kh = 0.1}``.

Layers along the last axis (z in 3D, up) are listed from the top of the model box down;
their thicknesses fill its height. A permeability's ``kv_kh`` makes the tensor
diag(k, .., kv_kh k), vertical along the last axis.
"""

from dataclasses import dataclass

import numpy as np

from .toml_values import check_keys, check_range, key_name, read_quantities, read_quantity


@dataclass(eq=False)
class LayeredField:
    """Layers along the last axis from the top of the box down: thicknesses (L,) [m]
    summing to its height, values (L,) (SI); kv_kh: the vertical-to-horizontal ratio of a
    permeability (None: isotropic)."""

    thicknesses: np.ndarray
    values: np.ndarray
    kv_kh: float | None = None

    def layer_of(self, cloud, upper):
        """(N,) the layer index (0 at the top) of every particle (one on a boundary belongs to
        the layer below it)."""
        depth = upper[-1] - cloud.points[:, -1]
        bottoms = np.cumsum(self.thicknesses)
        return np.minimum(np.searchsorted(bottoms, depth, side="right"), self.values.size - 1)

    def sample(self, cloud, lower, upper):
        """(N,) values, or (N, d, d) tensors diag(k, .., kv_kh k) with kv_kh."""
        values = self.values[self.layer_of(cloud, upper)]
        if self.kv_kh is None:
            return values
        scale = np.ones(cloud.dimension)
        scale[-1] = self.kv_kh
        return values[:, None, None] * np.diag(scale)[None]



def read_layered_field(spec, where, dimension, lower, upper):
    """The :class:`LayeredField` of a ``type = "layers"`` entry (``where``: its key)."""
    allowed = {"type", "thickness", "values"} | ({"kv_kh"} if dimension == "permeability"
                                                   else set())
    check_keys(spec, where, allowed, required=("thickness", "values"))
    thicknesses = read_quantities(spec, "thickness", "length", where)
    values = read_quantities(spec, "values", dimension, where)
    if thicknesses.size != values.size or thicknesses.size == 0:
        raise ValueError(f"{key_name(where, 'values')}: give one value per layer: "
                         f"{thicknesses.size} thicknesses and {values.size} values")
    if not np.all(thicknesses > 0):
        raise ValueError(f"{key_name(where, 'thickness')}: layer thicknesses must be positive, "
                         f"got {thicknesses.tolist()} m")
    height = float(upper[-1] - lower[-1])
    if abs(thicknesses.sum() - height) > 1e-9 * height:
        raise ValueError(f"{key_name(where, 'thickness')}: the layers add up to "
                         f"{thicknesses.sum():g} m; they must fill the box height {height:g} m "
                         "(listed from the top down)")
    if not np.all(values > 0):
        raise ValueError(f"{key_name(where, 'values')}: values must be positive, got "
                         f"{values.tolist()}")
    kv_kh = read_quantity(spec, "kv_kh", "dimensionless", where, default=None)
    if kv_kh is not None:
        check_range(kv_kh, key_name(where, "kv_kh"), 0.0, 1e3, lower_open=True)
    return LayeredField(thicknesses, values, kv_kh)
