"""The conservative scheme's refill: over a sequence of saturations (a water front moving
through clouds with material jumps and interface particles), refilling only the faces whose
tensor changed gives the values of a full fill bit for bit; its kernels against their twins."""

import numpy as np
import pytest

from resim import inclusion_lattice, perturbed_lattice
from resim.meshless.reconstruction import tensor_gradients
from resim.meshless.schemes.conservative import ConservativeScheme
from resim.meshless.schemes.face_fill import (
    changed_faces,
    flux_positions,
    particle_terms,
)
from resim.meshless.schemes.pair_means import normalised_inverses


def total_mobility(saturation):
    """(N,) Corey total mobility (exponents 2, 1 cP water, 5 cP oil) [1/(Pa s)]."""
    return saturation ** 2 / 1e-3 + (1.0 - saturation) ** 2 / 5e-3


def front(points, position):
    """(N,) water saturation of a front at ``position`` along the diagonal: 0.9 behind it,
    rising behind it as in Buckley-Leverett, 0 ahead (the mobility is then unchanged there)."""
    distance = points.sum(axis=1) / points.shape[1] - position
    return np.where(distance < 0.0, np.clip(0.6 - 2.0 * distance, 0.0, 0.9), 0.0)


def layered(cloud):
    """(N, d, d) anisotropic permeability, 100 times higher in the upper half [m^2]."""
    d = cloud.dimension
    base = np.eye(d) + 0.3 * (np.ones((d, d)) - np.eye(d))
    scale = np.where(cloud.points[:, -1] > 0.5, 100.0, 1.0)
    return 1e-13 * scale[:, None, None] * base


def inclusion(cloud):
    """(N, 2, 2) permeability 50 times lower in the inclusion (interface particles around it)."""
    scale = np.where(cloud.region == 1, 0.02, 1.0)
    return 1e-13 * scale[:, None, None] * np.array([[2.0, 0.5], [0.5, 1.0]])


CASES = {
    "2D jittered, layered": (lambda: perturbed_lattice([0, 0], [1, 1], 1 / 24, 0.3, seed=21),
                             layered),
    "2D inclusion": (lambda: inclusion_lattice([0, 0], [1, 1], 1 / 20, [0.5, 0.5], 0.25), inclusion),
    "3D jittered, layered": (lambda: perturbed_lattice([0] * 3, [1] * 3, 1 / 7, 0.25, seed=22),
                             layered),
}


@pytest.mark.parametrize("label", sorted(CASES))
def test_refill_is_bit_identical_to_a_full_fill(label):
    make_cloud, make_permeability = CASES[label]
    cloud = make_cloud()
    permeability = make_permeability(cloud)
    refilling, fresh = ConservativeScheme(cloud), ConservativeScheme(cloud)
    positions = list(np.linspace(-0.1, 1.2, 10)) + [1.2]     # the last one unchanged
    refilled = []
    previous = held = None
    for position in positions:
        tensor = permeability * total_mobility(front(cloud.points, position))[:, None, None]
        if previous is not None:
            offsets, neighbours, _ = refilling.stencil
            faces, _ = changed_faces(previous, tensor, offsets, neighbours,
                                     refilling.faces.left, refilling.faces.right)
            refilled.append(faces.size / refilling.faces.n_faces)
        data, tau = refilling.flux_parts(tensor, material=permeability)
        # a new material array each time: the fresh scheme fills every face
        full_data, full_tau = fresh.flux_parts(tensor, material=permeability.copy())
        assert np.array_equal(data, full_data) and np.array_equal(tau, full_tau)
        if held is not None:                  # values returned before and still held: unchanged
            assert np.array_equal(held[0], held[1])
        assert not data.flags.writeable and not tau.flags.writeable
        held = (data, data.copy())
        previous = tensor
    assert refilled[0] < 0.5 and refilled[-1] == 0.0


def test_a_refill_writes_in_place_only_when_no_returned_view_is_alive():
    cloud = perturbed_lattice([0, 0], [1, 1], 1 / 12, 0.3, seed=25)
    scheme = ConservativeScheme(cloud)
    permeability = layered(cloud)
    fields = [permeability * total_mobility(front(cloud.points, position))[:, None, None]
              for position in (0.2, 0.5, 0.8)]
    data, tau = scheme.flux_parts(fields[0], material=permeability)
    first, values = data, data.copy()
    data, tau = scheme.flux_parts(fields[1], material=permeability)      # ``first`` is held
    assert np.array_equal(first, values) and not np.shares_memory(first, data)
    address = data.__array_interface__["data"][0]
    del first, data, tau
    data, tau = scheme.flux_parts(fields[2], material=permeability)      # nothing is held
    assert data.__array_interface__["data"][0] == address
    assert np.array_equal(data, ConservativeScheme(cloud).flux_data(fields[2],
                                                                     material=permeability))
    with pytest.raises(ValueError):
        data[0] = 1.0


def test_a_new_material_or_tensor_shape_fills_everything():
    cloud = perturbed_lattice([0, 0], [1, 1], 1 / 12, 0.3, seed=23)
    scheme = ConservativeScheme(cloud)
    permeability = layered(cloud)
    tensor = permeability * total_mobility(front(cloud.points, 0.4))[:, None, None]
    scheme.flux_parts(tensor, material=permeability)
    other = permeability * np.where(cloud.points[:, 0] > 0.5, 10.0, 1.0)[:, None, None]
    assert np.array_equal(scheme.flux_data(tensor, material=other),
                          ConservativeScheme(cloud).flux_data(tensor, material=other))
    assert np.array_equal(scheme.flux_data(tensor), ConservativeScheme(cloud).flux_data(tensor))


def test_particle_terms_match_their_twins():
    cloud = perturbed_lattice([0, 0], [1, 1], 1 / 12, 0.3, seed=24)
    scheme = ConservativeScheme(cloud)
    tensor = layered(cloud) * total_mobility(front(cloud.points, 0.5))[:, None, None]
    offsets, neighbours, _ = scheme.stencil
    needed = np.random.default_rng(0).random(cloud.n_particles) < 0.5
    scales, inverses, gradient = particle_terms(tensor, needed, offsets, neighbours,
                                                scheme.gradient_coefficients)
    twin_scales, twin_inverses = normalised_inverses(tensor)
    twin_gradient = tensor_gradients(offsets, neighbours, scheme.gradient_coefficients, tensor)
    assert np.array_equal(scales[needed], twin_scales[needed])
    assert np.array_equal(inverses[needed], twin_inverses[needed])
    assert np.array_equal(gradient[needed], twin_gradient[needed])


def test_flux_positions_point_at_their_columns():
    cloud = perturbed_lattice([0, 0], [1, 1], 1 / 10, 0.3, seed=25)
    scheme = ConservativeScheme(cloud)
    faces = scheme.faces
    offsets, neighbours, _ = scheme.stencil
    indptr, positions = flux_positions(faces.left, faces.right, offsets, neighbours,
                                       scheme.flux_indptr, scheme.flux_indices)
    for f in range(faces.n_faces):
        a, b = faces.left[f], faces.right[f]
        columns = np.concatenate([[a, b], neighbours[offsets[a]:offsets[a + 1]],
                                  neighbours[offsets[b]:offsets[b + 1]]])
        row = scheme.flux_indices[scheme.flux_indptr[f]:scheme.flux_indptr[f + 1]]
        assert np.array_equal(row[positions[indptr[f]:indptr[f + 1]]], columns)


def test_changed_faces_are_those_near_a_changed_particle():
    cloud = perturbed_lattice([0, 0], [1, 1], 1 / 10, 0.3, seed=26)
    scheme = ConservativeScheme(cloud)
    faces = scheme.faces
    offsets, neighbours, _ = scheme.stencil
    tensor = layered(cloud)
    changed = tensor.copy()
    changed[17] *= 1.0 + 1e-16 * 4                        # one bit of one particle
    refill, needed = changed_faces(tensor, changed, offsets, neighbours, faces.left, faces.right)
    near = {17, *neighbours[offsets[17]:offsets[18]].tolist()}
    expected = [f for f in range(faces.n_faces) if faces.left[f] in near or faces.right[f] in near]
    assert refill.tolist() == expected
    assert np.array_equal(np.flatnonzero(needed),
                          np.unique(np.concatenate([faces.left[expected], faces.right[expected]])))
