"""Reservoir model files, property fields and rock (resim.scene.model, resim.scene.property_fields)."""

import numpy as np
import pytest

from resim import lattice
from resim.scene.property_fields import (AnisotropicField, LognormalField, RegularGrid,
                                   gaussian_random_field)
from resim.scene.model import Particles, load_model, read_model

MILLIDARCY = 9.869233e-16  # m^2


def model_data(permeability, porosity=0.2, upper=("600 m", "600 m"), **geometry):
    return {"geometry": {"lower": ["0 m"] * len(upper), "upper": list(upper), **geometry},
            "rock": {"porosity": porosity, "permeability": permeability}}


def constant_model(value="300 mD", **keywords):
    return read_model(model_data({"type": "constant", "value": value}, **keywords))


def test_constant_model_gives_isotropic_si_tensors_and_pore_volumes():
    model = constant_model(thickness="10 m")
    cloud = model.build_cloud(Particles(spacing=20.0))
    rock = model.rock(cloud)
    assert cloud.n_particles == 900
    assert rock.porosity.shape == (900,) and rock.permeability.shape == (900, 2, 2)
    np.testing.assert_allclose(rock.permeability, np.broadcast_to(300 * MILLIDARCY * np.eye(2),
                                                                  (900, 2, 2)), rtol=1e-6)
    assert rock.thickness == 10.0
    assert rock.pore_volumes(cloud.volumes).sum() == pytest.approx(600 * 600 * 10 * 0.2, rel=1e-12)


def test_3d_model_has_3x3_tensors_and_no_thickness():
    model = constant_model(upper=("100 m", "60 m", "20 m"))
    cloud = model.build_cloud(Particles(spacing=10.0))
    rock = model.rock(cloud)
    assert rock.permeability.shape == (cloud.n_particles, 3, 3) and rock.thickness == 1.0
    assert rock.pore_volumes(cloud.volumes).sum() == pytest.approx(100 * 60 * 20 * 0.2, rel=1e-12)
    with pytest.raises(ValueError, match=r"^geometry\.thickness: a 3D model has no thickness"):
        constant_model(upper=("100 m", "60 m", "20 m"), thickness="1 m")


def test_default_thickness_is_one_metre():
    assert constant_model().geometry.thickness == 1.0


def test_jitter_and_vertex_layout_choose_the_generator():
    model = constant_model()
    vertex = model.build_cloud(Particles(spacing=20.0, layout="vertex"))
    jittered = model.build_cloud(Particles(spacing=20.0, jitter=0.2, seed=3))
    assert vertex.n_particles == 31 * 31
    assert jittered.n_particles == 900
    offsets = jittered.points - model.build_cloud(Particles(spacing=20.0)).points
    assert 0 < np.abs(offsets).max() <= 0.2 * 20.0


@pytest.mark.parametrize("upper, message", [
    (("600 m",), r"geometry\.lower: expected 2 or 3 values, got 1"),
    (("600 m", "0 m"), r"geometry\.upper: \[600\.0, 0\.0\] must exceed lower"),
    (("600 m", "600 s"), r"geometry\.upper\[1\]: '600 s' has dimension of time"),
])
def test_bad_geometry_is_refused(upper, message):
    with pytest.raises(ValueError, match=message):
        constant_model(upper=upper)


def test_bad_rock_values_are_refused():
    with pytest.raises(ValueError, match=r"^rock\.porosity: 1\.2 is out of range; valid values lie in \(0, 1\]"):
        constant_model(porosity=1.2)
    with pytest.raises(ValueError, match=r"^rock\.permeability\.value: a bare number is taken as SI"):
        constant_model(value=300)
    with pytest.raises(ValueError, match=r"^rock\.permeability\.value: -1e-13 is out of range"):
        constant_model(value=-1e-13)
    with pytest.raises(ValueError, match=r"^rock\.permeability\.type: 'lognormla' is not valid "
                                         r"\(did you mean 'lognormal'\?\)"):
        read_model(model_data({"type": "lognormla"}))
    with pytest.raises(ValueError, match=r"^rock\.permeability\.valeu: unknown key \(did you mean 'value'\?\)"):
        read_model(model_data({"type": "constant", "valeu": "1 mD"}))
    with pytest.raises(ValueError, match=r"^rock\.porosity\.type: 'anisotropic' is not valid"):
        read_model(model_data({"type": "constant", "value": "1 mD"},
                              porosity={"type": "anisotropic", "k_max": 1, "k_min": 1, "angle": 0}))
    with pytest.raises(ValueError, match=r"^rock: missing required key|^rock\.permeability: missing"):
        read_model({"geometry": {"lower": [0, 0], "upper": [1, 1]}, "rock": {"porosity": 0.2}})


def test_unknown_top_level_key_of_a_model_suggests_the_nearest():
    data = model_data({"type": "constant", "value": "1 mD"})
    data["geometri"] = data.pop("geometry")
    with pytest.raises(ValueError, match=r"^geometri: unknown key \(did you mean 'geometry'\?\)"):
        read_model(data)


def test_spacing_must_divide_the_box():
    model = constant_model()
    with pytest.raises(ValueError, match=r"^particles\.spacing: 7 m must divide the box lengths"):
        model.build_cloud(Particles(spacing=7.0))


# ------------------------------------------------------------------------------ anisotropic


def anisotropic_model(angle="30 deg", **extra):
    return read_model(model_data({"type": "anisotropic", "k_max": "300 mD", "k_min": "30 mD",
                                  "angle": angle, **extra}, upper=extra.pop("upper", ("600 m", "600 m"))))


def test_anisotropic_tensor_eigenvalues_and_angle():
    model = anisotropic_model()
    rock = model.rock(model.build_cloud(Particles(spacing=50.0)))
    eigenvalues, eigenvectors = np.linalg.eigh(rock.permeability)
    np.testing.assert_allclose(eigenvalues / MILLIDARCY,
                               np.broadcast_to([30.0, 300.0], eigenvalues.shape), rtol=1e-6)
    major = eigenvectors[:, :, 1]
    angle = np.degrees(np.arctan2(major[:, 1], major[:, 0])) % 180.0
    np.testing.assert_allclose(angle, 30.0, atol=1e-9)
    expected = np.array([[300 * 0.75 + 30 * 0.25, 270 * np.sqrt(3) / 4],
                         [270 * np.sqrt(3) / 4, 300 * 0.25 + 30 * 0.75]]) * MILLIDARCY
    np.testing.assert_allclose(rock.permeability[0], expected, rtol=1e-6)


def test_anisotropic_tensor_in_3d_has_a_vertical_value():
    tensor = AnisotropicField(300.0, 30.0, np.pi / 2, k_vertical=3.0).tensor(3)
    np.testing.assert_allclose(tensor, np.diag([30.0, 300.0, 3.0]), atol=1e-12)
    assert AnisotropicField(300.0, 30.0, 0.0).tensor(3)[2, 2] == 30.0


def test_anisotropic_k_min_above_k_max_is_refused():
    with pytest.raises(ValueError, match=r"^rock\.permeability\.k_min: .* out of range"):
        read_model(model_data({"type": "anisotropic", "k_max": "30 mD", "k_min": "300 mD",
                               "angle": "0 deg"}))
    with pytest.raises(ValueError, match=r"^rock\.permeability\.k_vertical: unknown key"):
        read_model(model_data({"type": "anisotropic", "k_max": "300 mD", "k_min": "30 mD",
                               "angle": "0 deg", "k_vertical": "1 mD"}))


# ------------------------------------------------------------------------------ log-normal


def test_gaussian_random_field_has_unit_variance_and_gaussian_correlation():
    steps = np.array([2.5, 2.5])
    correlation_length = 10.0
    field = gaussian_random_field((401, 401), steps, correlation_length, seed=11)
    assert abs(field.mean()) < 0.08
    assert field.std() == pytest.approx(1.0, abs=0.05)
    lag = int(correlation_length / steps[0])
    along_x = np.mean(field[lag:] * field[:-lag]) / field.var()
    along_y = np.mean(field[:, lag:] * field[:, :-lag]) / field.var()
    assert along_x == pytest.approx(np.exp(-1.0), abs=0.05)
    assert along_y == pytest.approx(np.exp(-1.0), abs=0.05)
    far = 4 * lag
    assert abs(np.mean(field[far:] * field[:-far])) < 0.05


def test_lognormal_field_geometric_mean_and_sigma_log_over_a_large_grid():
    field = LognormalField(mean=100 * MILLIDARCY, sigma_log=0.8, correlation_length=10.0, seed=5,
                           grid_spacing=2.5)
    grid = field.grid(np.zeros(2), np.array([1000.0, 1000.0]))
    assert grid.values.shape == (401, 401)
    log_values = grid.values
    assert np.exp(log_values.mean()) / (100 * MILLIDARCY) == pytest.approx(1.0, abs=0.08 * 0.8)
    assert log_values.std() == pytest.approx(0.8, rel=0.05)


def lognormal_model(seed=2017):
    return read_model(model_data({"type": "lognormal", "mean": "100 mD", "sigma_log": 1.0,
                                  "correlation_length": "60 m", "seed": seed}))


def test_lognormal_field_does_not_change_when_the_particles_are_refined():
    model = lognormal_model()
    coarse = model.build_cloud(Particles(spacing=20.0, layout="vertex"))
    fine = model.build_cloud(Particles(spacing=10.0, layout="vertex"))
    k_coarse = model.rock(coarse).permeability[:, 0, 0]
    k_fine = model.rock(fine).permeability[:, 0, 0]
    index = {tuple(np.round(p, 6)): i for i, p in enumerate(fine.points)}
    shared = np.array([index[tuple(np.round(p, 6))] for p in coarse.points])
    np.testing.assert_allclose(k_fine[shared], k_coarse, rtol=1e-12)
    assert k_fine.std() > 0.5 * k_fine.mean()  # a genuinely heterogeneous field


def test_lognormal_seed_selects_the_realisation():
    cloud = lattice([0, 0], [600, 600], 30.0, layout="cell")
    same = [lognormal_model(seed=1).rock(cloud).permeability for _ in range(2)]
    other = lognormal_model(seed=2).rock(cloud).permeability
    np.testing.assert_array_equal(same[0], same[1])
    assert not np.allclose(same[0], other, rtol=0.1, atol=0.0)


def test_lognormal_porosity_above_one_is_refused_at_sampling():
    model = read_model(model_data({"type": "constant", "value": "100 mD"},
                                  porosity={"type": "lognormal", "mean": 0.6, "sigma_log": 1.0,
                                            "correlation_length": "60 m"}))
    with pytest.raises(ValueError, match=r"^rock\.porosity: the field gives porosity .* must lie in \(0, 1\]"):
        model.rock(model.build_cloud(Particles(spacing=20.0)))


def test_huge_random_field_grid_is_refused():
    with pytest.raises(ValueError, match=r"^rock\.permeability\.grid_spacing: the random-field grid"):
        read_model(model_data({"type": "lognormal", "mean": "100 mD", "sigma_log": 1.0,
                               "correlation_length": "60 m", "grid_spacing": "0.1 m"}))


def test_multilinear_sampling_is_exact_for_linear_functions():
    lower, upper = np.array([0.0, 0.0]), np.array([10.0, 4.0])
    x, y = np.meshgrid(np.linspace(0, 10, 6), np.linspace(0, 4, 5), indexing="ij")
    grid = RegularGrid(lower, upper, 3.0 + 2.0 * x - 0.5 * y, cell_centred=False)
    points = np.random.default_rng(0).uniform(lower, upper, size=(50, 2))
    np.testing.assert_allclose(grid.sample(points), 3.0 + 2.0 * points[:, 0] - 0.5 * points[:, 1],
                               rtol=1e-12)


# ------------------------------------------------------------------------------ inclusion


def inclusion_model(inclusion="1 mD", centre=("300 m", "300 m"), radius="100 m"):
    return read_model(model_data({"type": "inclusion", "background": "100 mD", "inclusion": inclusion,
                                  "centre": list(centre), "radius": radius}))


def test_inclusion_particles_get_the_inclusion_value():
    model = inclusion_model()
    cloud = model.build_cloud(Particles(spacing=10.0, layout="vertex"))
    k = model.rock(cloud).permeability[:, 0, 0] / MILLIDARCY
    distance = np.linalg.norm(cloud.points - 300.0, axis=1)
    assert cloud.interface.sum() > 0
    np.testing.assert_allclose(k[cloud.interface], 1.0, rtol=1e-6)
    np.testing.assert_allclose(k[distance < 99.0], 1.0, rtol=1e-6)
    np.testing.assert_allclose(k[distance > 101.0], 100.0, rtol=1e-6)


def test_inclusion_needs_a_vertex_layout_and_its_own_cloud():
    model = inclusion_model()
    with pytest.raises(ValueError, match=r"^particles\.layout: a model with an inclusion .* layout = \"vertex\""):
        model.build_cloud(Particles(spacing=10.0))
    with pytest.raises(ValueError, match="build the cloud with ReservoirModel.build_cloud"):
        model.rock(lattice([0, 0], [600, 600], 20.0))


def test_inclusion_must_lie_inside_the_box():
    with pytest.raises(ValueError, match=r"^rock\.permeability\.radius: the inclusion .* must lie inside"):
        inclusion_model(centre=("50 m", "300 m"))
    with pytest.raises(ValueError, match=r"^rock\.permeability\.centre: expected 2 values, got 3"):
        inclusion_model(centre=("50 m", "300 m", "1 m"))


# ------------------------------------------------------------------------------ file


def test_file_permeability_in_millidarcy_by_default(tmp_path):
    values = np.arange(1.0, 7.0).reshape(3, 2) * 10.0  # 3 x 2 cells of 200 m x 300 m
    np.save(tmp_path / "perm.npy", values)
    model_file = tmp_path / "model.toml"
    model_file.write_text('[geometry]\nlower = [0, 0]\nupper = ["600 m", "600 m"]\n'
                          '[rock]\nporosity = 0.25\n'
                          '[rock.permeability]\ntype = "file"\npath = "perm.npy"\n')
    model = load_model(model_file)
    cloud = model.build_cloud(Particles(spacing=50.0))
    k = model.rock(cloud).permeability[:, 0, 0] / MILLIDARCY
    cell = (np.minimum(cloud.points // [200.0, 300.0], [2, 1])).astype(int)
    np.testing.assert_allclose(k, values[cell[:, 0], cell[:, 1]], rtol=1e-6)
    assert model.path == model_file and "perm.npy" in model.text


def test_file_permeability_with_a_unit_and_bad_files(tmp_path):
    np.save(tmp_path / "perm.npy", np.full((4, 4), 2.0))
    np.save(tmp_path / "flat.npy", np.full(16, 2.0))
    spec = {"type": "file", "path": "perm.npy", "unit": "D"}
    data = model_data(spec)
    model = read_model(data, path=tmp_path / "model.toml")
    np.testing.assert_allclose(model.permeability.values, 2 * 1000 * MILLIDARCY, rtol=1e-6)
    with pytest.raises(ValueError, match=r"^rock\.permeability\.path: expected a non-empty 2-dimensional numeric array"):
        read_model(model_data({"type": "file", "path": "flat.npy"}), path=tmp_path / "model.toml")
    with pytest.raises(ValueError, match=r"^rock\.permeability\.path: file .* not found"):
        read_model(model_data({"type": "file", "path": "none.npy"}), path=tmp_path / "model.toml")
    with pytest.raises(ValueError, match=r"^rock\.permeability\.unit: '1 bar' has dimension of pressure"):
        read_model(model_data({**spec, "unit": "bar"}), path=tmp_path / "model.toml")


def test_missing_model_file_is_named(tmp_path):
    with pytest.raises(ValueError, match="file not found"):
        load_model(tmp_path / "nothing.toml")
