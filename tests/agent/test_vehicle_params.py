"""The paper's numbers (section III-A) and what follows from them directly."""

from __future__ import annotations

import numpy as np
import pytest

from acomms_sim.agent.dynamics.params import VehicleParams


def test_the_vehicle_is_about_122_N_heavy_in_water():
    p = VehicleParams()
    m, V, rho, g = 31.75, 0.0193, 998.2, 9.81  # eqs. 1, 2, 4 and g
    assert p.weight_N == pytest.approx(m * g)
    assert p.buoyancy_N == pytest.approx(rho * V * g)
    assert p.in_water_weight_N == pytest.approx(m * g - rho * V * g)
    assert p.in_water_weight_N == pytest.approx(122.5, abs=0.05)


def test_mass_matrix_is_m_and_the_inertia_tensor_when_added_mass_is_zero():
    p = VehicleParams()
    assert np.allclose(p.mass_matrix, np.diag([31.75, 31.75, 31.75, 2.03, 2.13, 0.7625]))
    assert np.allclose(p.mass_matrix @ p.mass_matrix_inv, np.eye(6))


def test_added_mass_adds_to_the_mass_matrix():
    ma = np.diag([5.0, 10.0, 12.0, 0.1, 0.2, 0.3])
    p = VehicleParams(added_mass=ma)
    assert np.allclose(p.mass_matrix, VehicleParams().mass_matrix + ma)


def test_cg_offset_couples_translation_and_rotation():
    # Fossen (2021) eq. 3.44: M_rb = [[m I, -m S(r_g)], [m S(r_g), I_g - m S(r_g)^2]].
    r = np.array([0.0, 0.0, -0.02])
    p = VehicleParams(cg_offset_m=r)
    m = 31.75
    # -m S(r_g)[0, 1] = -m (-z_g) = m z_g: the surge force from a pitch acceleration.
    assert p.mass_matrix[0, 4] == pytest.approx(m * r[2])  # Fossen: element (1,5) = m z_g
    assert np.allclose(p.mass_matrix, p.mass_matrix.T)
    # Righting moment: with the CG 2 cm below the CB, a roll of phi gives K = -W 0.02 sin(phi).
    assert p.restoring_map[3, 1] == pytest.approx(-p.weight_N * 0.02)


def test_from_dict_takes_plain_lists_and_rejects_unknown_keys():
    p = VehicleParams.from_dict({"mass_kg": 30.0, "inertia": [[2, 0, 0], [0, 2, 0], [0, 0, 1]]})
    assert p.mass_kg == 30.0 and p.inertia[2, 2] == 1.0
    assert VehicleParams.from_dict(VehicleParams().to_dict()) == VehicleParams()
    with pytest.raises(ValueError, match="unknown"):
        VehicleParams.from_dict({"mass": 30.0})


@pytest.mark.parametrize("bad", [
    {"mass_kg": -1.0}, {"volume_m3": 0.0}, {"inertia": np.eye(2)},
    {"inertia": np.diag([1.0, -1.0, 1.0])}, {"damping_linear": -np.ones(6)},
    {"allocation": np.zeros((6, 7))}, {"added_mass": np.triu(np.ones((6, 6)))},
    {"added_mass": -100.0 * np.eye(6)}, {"thruster_voltage_v": 12},
])
def test_nonsense_is_rejected(bad):
    with pytest.raises(ValueError):
        VehicleParams(**bad)


def test_params_are_frozen_hashable_and_compare_by_value():
    a, b = VehicleParams(), VehicleParams()
    assert a == b and hash(a) == hash(b)
    assert a != VehicleParams(mass_kg=30.0)
    with pytest.raises(AttributeError):
        a.mass_kg = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        a.inertia[0, 0] = 1.0
