"""The Blue Robotics T200 at 16 V: the measured curve, its deadband, what a thruster delivers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from acomms_sim.agent.dynamics.thrusters import (
    KGF_N,
    delivered_thrust,
    load_t200_curve,
    pwm_to_thrust,
    thrust_to_pwm,
)

# The 16 V table of shared/reference/acoustics.md section 3 (PWM us -> kgf), as published.
PUBLISHED = [(1100, -4.069), (1148, -3.520), (1200, -2.708), (1248, -2.082), (1300, -1.438),
             (1348, -0.943), (1400, -0.481), (1440, -0.181), (1468, -0.036), (1532, 0.041),
             (1560, 0.218), (1600, 0.603), (1648, 1.143), (1700, 1.823), (1748, 2.576),
             (1800, 3.420), (1848, 4.382), (1900, 5.245)]


@pytest.mark.parametrize(("pwm", "kgf"), PUBLISHED)
def test_curve_matches_the_published_points(pwm, kgf):
    assert pwm_to_thrust(pwm) / KGF_N == pytest.approx(kgf, abs=5e-4)


def test_deadband_1472_to_1528_us_gives_no_thrust():
    inside = np.arange(1472, 1529, 1.0)
    assert np.all(pwm_to_thrust(inside) == 0.0)
    assert pwm_to_thrust(1468) < 0.0 < pwm_to_thrust(1532)
    assert load_t200_curve().deadband_us == (1472.0, 1528.0)


def test_limits_are_the_curve_ends():
    c = load_t200_curve()
    assert c.max_forward_N == pytest.approx(5.24504 * 9.80665)
    assert c.max_reverse_N == pytest.approx(-4.06948 * 9.80665)
    assert delivered_thrust([1e3, -1e3]) == pytest.approx([c.max_forward_N, c.max_reverse_N])
    assert thrust_to_pwm([1e3, -1e3]) == pytest.approx([1900.0, 1100.0])


def test_driver_skips_the_deadband():
    assert thrust_to_pwm(0.0) == 1500.0
    assert 1528.0 < thrust_to_pwm(0.1) < 1532.0
    assert 1468.0 < thrust_to_pwm(-0.1) < 1472.0
    assert delivered_thrust(0.1) == pytest.approx(0.1)


def test_naive_driver_loses_small_commands_in_the_deadband():
    # 0.3 N: the collapsed inverse maps it to 1500 + 32 * 0.3 / 0.4003 = 1524 us, in the band.
    assert thrust_to_pwm(0.3, compensate_deadband=False) == pytest.approx(
        1500 + 32 * 0.3 / (0.04082 * KGF_N))
    assert delivered_thrust(0.3, compensate_deadband=False) == 0.0
    assert delivered_thrust(-0.3, compensate_deadband=False) == 0.0
    assert delivered_thrust(5.0, compensate_deadband=False) == pytest.approx(5.0)


@given(st.lists(st.floats(-200, 200), min_size=1, max_size=16))
def test_compensated_delivery_is_the_pwm_round_trip_and_the_clipped_command(cmds):
    c = load_t200_curve()
    through_pwm = pwm_to_thrust(thrust_to_pwm(np.array(cmds)))
    assert np.allclose(through_pwm, np.clip(cmds, c.max_reverse_N, c.max_forward_N),
                       atol=1e-9)
    assert np.allclose(delivered_thrust(np.array(cmds)), through_pwm, atol=1e-9)


@given(st.floats(-200, 200), st.floats(-200, 200))
def test_delivery_is_monotone(a, b):
    lo, hi = sorted((a, b))
    for comp in (True, False):
        assert delivered_thrust(lo, compensate_deadband=comp) <= delivered_thrust(
            hi, compensate_deadband=comp) + 1e-12


def test_batched_shapes_are_kept():
    assert delivered_thrust(np.zeros((3, 8))).shape == (3, 8)
