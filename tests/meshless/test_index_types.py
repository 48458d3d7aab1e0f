"""The memory-saving paths of the meshless layer give what the plain ones give, bit for bit:
int32 index arrays against int64 ones (forced by an int32 limit below every value), and the
cell kernel's first pass in chunks against one pass over every particle."""

import numpy as np
import pytest

from resim import perturbed_lattice
from resim.meshless import faces as faces_module
from resim.meshless import sparsity
from resim.meshless.faces import virtual_faces
from resim.meshless.refined import refined_lattice
from resim.meshless.schemes.conservative import ConservativeScheme

CLOUDS = {
    "2D jittered": lambda: perturbed_lattice([0, 0], [1, 1], 1 / 16, 0.4, seed=3),
    # cells the neighbour lists cannot close: the retry pass after the chunked one
    "2D short support": lambda: perturbed_lattice([0, 0], [1, 1], 1 / 16, 0.4, seed=3,
                                                  smoothing_ratio=0.6),
    "2D refined": lambda: refined_lattice([0, 0], [1, 1], 1 / 8, [[0.3, 0.4]], 4, 0.4,
                                          jitter=0.25, seed=5),
    "3D jittered": lambda: perturbed_lattice([0] * 3, [1] * 3, 1 / 6, 0.25, seed=6),
}

SCHEME_ARRAYS = ("flux_indptr", "flux_indices", "indptr", "indices", "diagonal_position")
OFFSET_ARRAYS = ("left_offset", "right_offset")     # within a row: the smallest unsigned type


def test_index_dtype_is_int32_up_to_its_limit():
    assert sparsity.index_dtype(0) is np.int32
    assert sparsity.index_dtype(2**31 - 1) is np.int32
    assert sparsity.index_dtype(2**31) is np.int64


def built(make, monkeypatch, wide):
    """(cloud, scheme) built with int64 index arrays everywhere (wide) or as they come."""
    with monkeypatch.context() as patch:
        if wide:
            patch.setattr(sparsity, "INT32_LIMIT", -1)
        cloud = make()
        return cloud, ConservativeScheme(cloud)


def varied_tensor(cloud, seed):
    """(N, d, d) a smooth anisotropic field times a random positive scalar per particle."""
    d = cloud.dimension
    base = 3.0 * np.eye(d) + 0.5 * (np.ones((d, d)) - np.eye(d))
    scale = np.random.default_rng(seed).uniform(0.5, 2.0, cloud.n_particles)
    return base[None] * (scale * (1.0 + cloud.points[:, 0]))[:, None, None]


@pytest.mark.parametrize("label", sorted(CLOUDS))
def test_int32_patterns_give_the_int64_scheme_bit_for_bit(label, monkeypatch):
    narrow_cloud, narrow = built(CLOUDS[label], monkeypatch, wide=False)
    wide_cloud, wide = built(CLOUDS[label], monkeypatch, wide=True)
    assert narrow_cloud.neighbour_indices.dtype == np.int32
    assert wide_cloud.neighbour_indices.dtype == np.int64
    assert np.array_equal(narrow_cloud.neighbour_indices, wide_cloud.neighbour_indices)
    for name in SCHEME_ARRAYS:
        assert getattr(narrow, name).dtype == np.int32, name
        assert getattr(wide, name).dtype == np.int64, name
        assert np.array_equal(getattr(narrow, name), getattr(wide, name)), name
    for name in OFFSET_ARRAYS:
        assert getattr(narrow, name).dtype == np.uint8, name
        assert np.array_equal(getattr(narrow, name), getattr(wide, name)), name
    assert narrow.stencil[1].dtype == np.int32 and wide.stencil[1].dtype == np.int64
    assert narrow.faces.left.dtype == np.int32 and wide.faces.left.dtype == np.int64
    for k in range(3):
        assert np.array_equal(narrow.stencil[k], wide.stencil[k])
    for name in ("left", "right", "area", "centroid", "volumes", "side_area", "side_centroid"):
        assert np.array_equal(getattr(narrow.faces, name), getattr(wide.faces, name)), name
    # a fill, then a refill where a third of the particles changed: values alike, every bit
    tensor = varied_tensor(narrow_cloud, 1)
    changed = tensor.copy()
    changed[::3] *= 1.7
    for field in (tensor, changed):
        narrow_data, narrow_tau = narrow.flux_parts(field)
        wide_data, wide_tau = wide.flux_parts(field)
        assert np.array_equal(narrow_data, wide_data) and np.array_equal(narrow_tau, wide_tau)
        narrow_matrix = narrow.matrix(narrow.divergence(narrow_data))
        wide_matrix = wide.matrix(wide.divergence(wide_data))
        assert narrow_matrix.indices.dtype == np.int32      # scipy kept the pattern as it is
        assert np.shares_memory(narrow_matrix.indices, narrow.indices)
        assert np.array_equal(narrow_matrix.data, wide_matrix.data)
        assert (narrow_matrix != wide_matrix).nnz == 0


@pytest.mark.parametrize("label", sorted(CLOUDS))
def test_chunked_first_pass_gives_the_one_pass_faces_bit_for_bit(label, monkeypatch):
    cloud = CLOUDS[label]()
    monkeypatch.setattr(faces_module, "CHUNK_PARTICLES", cloud.n_particles + 1)
    whole = virtual_faces(cloud)
    monkeypatch.setattr(faces_module, "CHUNK_PARTICLES", 7)       # many chunks, a short last
    chunked = virtual_faces(cloud)
    assert whole.n_faces == chunked.n_faces > 0
    for name in ("left", "right", "area", "centroid", "volumes", "side_area", "side_centroid"):
        assert np.array_equal(getattr(whole, name), getattr(chunked, name)), name
