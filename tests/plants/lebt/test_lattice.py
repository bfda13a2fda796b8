"""Lattice loading, validation and the G-map (eq. G-map)."""

import copy

import numpy as np
import pytest
import yaml

from esdrl.plants.lebt.lattice import (
    DEFAULT_LATTICE_PATH,
    gradient_profile,
    lattice_from_dict,
    load_lattice,
    quad_focusing,
)


@pytest.fixture(scope="module")
def cfg():
    with open(DEFAULT_LATTICE_PATH) as f:
        return yaml.safe_load(f)


@pytest.fixture(scope="module")
def lat():
    return load_lattice()


def test_loads_the_paper_numbers(lat):
    assert lat.n_quads == 22 and lat.quad_names[0] == "Q1" and lat.quad_names[-1] == "Q22"
    assert lat.n_points == 4000 and lat.z[0] == 0.0 and lat.z_max == pytest.approx(11.70)
    assert lat.dz == pytest.approx(2.92573e-3, rel=1e-5)
    assert lat.r_max == pytest.approx(25.4e-3)
    q1, q9, q10 = (lat.quad_index(n) for n in ("Q1", "Q9", "Q10"))
    assert lat.quad_nominal[q1] == pytest.approx(1.21) and lat.quad_nominal[q10] == pytest.approx(3.5)
    gap = lat.quad_start[q10] - (lat.quad_start[q9] + lat.quad_length[q9])
    assert gap == pytest.approx(0.176, abs=1e-12)
    np.testing.assert_allclose(lat.init_low, [1.5e-3, 1.5e-3, -1e-2, -1e-2])
    np.testing.assert_allclose(lat.init_high, [4.5e-3, 4.5e-3, 1e-2, 1e-2])
    assert lat.gradient_limits == (0.0, 6.0)
    assert set(lat.quad_sigma) == {-1.0, 1.0}


def test_no_quad_edge_lies_on_the_grid(lat):
    edges = np.concatenate((lat.quad_start, lat.quad_start + lat.quad_length))
    assert np.min(np.abs(edges[:, None] - lat.z[None, :])) > 1e-6


def test_arrays_are_read_only(lat):
    with pytest.raises(ValueError):
        lat.quad_nominal[0] = 0.0
    with pytest.raises(ValueError):
        lat.z[0] = 1.0


def test_unknown_quad_name(lat):
    with pytest.raises(ValueError, match="no quad named 'Q23'"):
        lat.quad_index("Q23")


def _broken(cfg, edit):
    c = copy.deepcopy(cfg)
    edit(c)
    return c


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda c: c["quads"][9].__setitem__(1, 4.20), r"quads\[9\] \(Q10\).*must not overlap"),
        (lambda c: c["grid"].__setitem__("n_points", 1), r"grid.n_points: must be an integer >= 2"),
        (lambda c: c["grid"].__setitem__("n_points", 10.5), r"grid.n_points"),
        (lambda c: c["quads"][3].__setitem__(3, 2), r"quads\[3\] \(Q4\).sigma: must be \+1 or -1"),
        (lambda c: c["quads"][0].__setitem__(2, 0.0), r"quads\[0\] \(Q1\).length: must be a finite number > 0"),
        (lambda c: c["quads"][21].__setitem__(2, 1.0), r"quads\[21\] \(Q22\).*beyond grid.z_max_m"),
        (lambda c: c["quads"][1].__setitem__(0, "Q1"), r"quads\[1\].name: duplicate name 'Q1'"),
        (lambda c: c["quads"][2].__setitem__(4, 7.0), r"quads\[2\] \(Q3\).nominal: must lie in gradient_limits"),
        (lambda c: c["quads"].__setitem__(4, [1, 2, 3]), r"quads\[4\]: must be \[name, start_m"),
        (lambda c: c["beam"].pop("kinetic_energy_MeV"), r"beam.kinetic_energy_MeV: missing"),
        (
            lambda c: c["beam"].__setitem__("kinetic_energy_MeV", float("nan")),
            r"beam.kinetic_energy_MeV: must be a finite",
        ),
        (
            lambda c: c["beam"].__setitem__("species", "He++"),
            r"beam.species: 'He\+\+' is not known; allowed: \['H\+'\]",
        ),
        (lambda c: c["beam"].__setitem__("emittance_x_m_rad", -1e-5), r"beam.emittance_x_m_rad: must be a finite"),
        (lambda c: c["beam"].__setitem__("current_A", float("nan")), r"beam.current_A: must be finite"),
        (lambda c: c.__setitem__("aperture_r_max_m", 0.0), r"aperture_r_max_m: must be a finite number > 0"),
        (lambda c: c["initial_condition"].__setitem__("low", [5e-3, 1.5e-3, -1e-2, -1e-2]), r"low <= nominal <= high"),
        (lambda c: c["initial_condition"].__setitem__("high", [1, 2, 3]), r"initial_condition.high: must be 4"),
        (lambda c: c.__setitem__("gradient_limits_T_per_m", [6.0, 0.0]), r"gradient_limits_T_per_m"),
    ],
)
def test_validation_names_the_field(cfg, edit, message):
    with pytest.raises(ValueError, match=message):
        lattice_from_dict(_broken(cfg, edit))


def test_load_from_a_path(tmp_path, cfg):
    c = _broken(cfg, lambda c: c["grid"].__setitem__("n_points", 101))
    p = tmp_path / "lat.yaml"
    p.write_text(yaml.safe_dump(c))
    lat = load_lattice(p)
    assert lat.n_points == 101 and lat.z[-1] == pytest.approx(11.7)


def test_quad_focusing_signs_and_shift(lat):
    g = np.tile(lat.quad_nominal, (2, 1))
    shift = np.zeros((2, 22))
    shift[1, 9] = 0.15
    q_start, q_end, kx, ky = quad_focusing(lat, g, shift)
    np.testing.assert_allclose(kx[0], lat.quad_sigma * lat.quad_nominal / lat.brho, rtol=1e-15)
    np.testing.assert_array_equal(ky, -kx)
    assert q_start[1, 9] == pytest.approx(4.445 + 0.15) and q_end[1, 9] == pytest.approx(4.525 + 0.15)
    np.testing.assert_array_equal(np.delete(q_start[1], 9), np.delete(q_start[0], 9))
    with pytest.raises(ValueError, match=r"gradients: must have shape \(B, 22\)"):
        quad_focusing(lat, np.ones(21))
    with pytest.raises(ValueError, match="quad_shift: batch size 3 does not match 2"):
        quad_focusing(lat, g, np.zeros((3, 22)))
    with pytest.raises(ValueError, match="gradients: must be finite"):
        quad_focusing(lat, np.full(22, np.nan))


def test_gradient_profile_is_the_g_map(lat):
    q10 = lat.quad_index("Q10")
    mid = lat.quad_start + 0.5 * lat.quad_length
    np.testing.assert_allclose(
        gradient_profile(lat, lat.quad_nominal, mid), lat.quad_sigma * lat.quad_nominal, rtol=1e-12
    )
    drift = lat.quad_start[q10] - 0.05
    assert gradient_profile(lat, lat.quad_nominal, [drift])[0] == 0.0
    shift = np.zeros(22)
    shift[q10] = 0.15
    g = gradient_profile(lat, lat.quad_nominal, [mid[q10], mid[q10] + 0.15], shift)
    np.testing.assert_allclose(g, [0.0, -3.5])


def test_brho_and_perveance_come_from_the_beam_and_match_the_stated_values(lat):
    """0.75 MeV H+ at 15 mA: B rho = 0.125163 T m and K = 2.9974e-5 as stated (rounded) in the lattice file."""
    from esdrl.plants.lebt.lattice import beam_constants

    assert lat.brho == pytest.approx(0.125163, rel=1e-6) and lat.K == pytest.approx(2.9974e-5, rel=2e-5)
    assert (lat.brho, lat.K) == beam_constants("H+", 0.75, 0.015)
    brho2, k2 = beam_constants("H+", 3.0, 0.030)  # K ~ I / (beta gamma)^3: twice the current, ~8x less per beta^3
    assert brho2 == pytest.approx(2 * lat.brho, rel=1e-3) and k2 == pytest.approx(2 * lat.K / 8, rel=5e-3)


@pytest.mark.parametrize("field, value", [("r_max", float("nan")), ("eps_x", 0.0), ("K", -1.0), ("brho", float("inf"))])
def test_beam_constants_are_checked_on_any_lattice(lat, field, value):
    import dataclasses

    with pytest.raises(ValueError, match=f"Lattice.{field}"):
        dataclasses.replace(lat, **{field: value})


@pytest.mark.parametrize(
    "quad, shift, message",
    [
        (9, 0.85, r"env 1 makes Q10 \[5.2950, 5.3750\] m and Q11 \[5.3380, 5.4180\] m overlap"),
        (0, -0.20, r"env 1 moves Q1 to \[-0.0470, 0.0530\] m; allowed: shifts that keep every quad inside"),
        (21, 0.40, r"env 1 moves Q22 to"),
    ],
)
def test_a_shift_that_overlaps_quads_or_leaves_the_grid_is_rejected(lat, quad, shift, message):
    shifts = np.zeros((2, 22))
    shifts[1, quad] = shift
    with pytest.raises(ValueError, match=message):
        quad_focusing(lat, np.tile(lat.quad_nominal, (2, 1)), shifts)


def test_a_bad_lattice_value_is_a_user_error_naming_the_field():
    from esdrl.errors import UserError
    from esdrl.plants.lebt.lattice import LatticeError, lattice_from_dict

    with pytest.raises(LatticeError, match=r"lattice.grid: missing \(required field\)") as err:
        lattice_from_dict({"beam": {}, "quads": []})
    assert isinstance(err.value, UserError)
