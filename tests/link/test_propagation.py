"""Acoustic formulas against the values in shared/reference/acoustics.md (sections 1.1-1.5),
which were computed there from the published formulas (Thorp 1967 via ns-3, Stojanovic 2007,
Mackenzie 1981)."""

from __future__ import annotations

import math

import pytest

from acomms_sim.link.loss.snr import LinkBudget
from acomms_sim.link.propagation import (
    ConstantSpeedPropagation,
    ThorpPropagation,
    mackenzie,
    noise_in_band_db,
    thorp_absorption_db_per_km,
    thorp_path_loss_db,
    wenz_noise_psd_db,
)
from acomms_sim.scenario.build import build_world
from acomms_sim.trace.sinks import MemorySink
from tests.conftest import scenario


@pytest.mark.parametrize(("f_khz", "db_per_km"), [
    ("1", "0.069"), ("5", "0.382"), ("10", "1.187"), ("12", "1.645"), ("20", "4.134"),
    ("25", "6.105"), ("50", "17.47"), ("100", "34.07")])
def test_thorp_absorption_matches_reference_table(f_khz, db_per_km):
    # the table is rounded: agree to half a unit of its last digit
    half_unit = 0.5 * 10.0 ** -len(db_per_km.split(".")[1])
    assert thorp_absorption_db_per_km(float(f_khz)) == pytest.approx(float(db_per_km),
                                                                     abs=half_unit + 1e-12)


def test_thorp_low_frequency_branch():
    # below 0.4 kHz: 0.002 + 0.11 f^2/(1+f^2) + 0.011 f^2, at f = 0.2 by hand
    f2 = 0.04
    assert thorp_absorption_db_per_km(0.2) == pytest.approx(0.002 + 0.11 * f2 / 1.04 + 0.011 * f2)


@pytest.mark.parametrize(("f_khz", "expected"), [
    (10, [30.1, 41.1, 46.2, 51.9, 61.4]), (25, [30.6, 43.5, 51.1, 61.7, 86.0])])
def test_path_loss_table(f_khz, expected):
    got = [thorp_path_loss_db(d, f_khz, 1.5) for d in (100, 500, 1000, 2000, 5000)]
    assert got == pytest.approx(expected, abs=0.051)


@pytest.mark.parametrize(("f_khz", "shipping", "wind", "db"), [
    (10, 0.5, 5.0, 46.1), (25, 0.5, 5.0, 38.5), (50, 0.5, 5.0, 32.8),
    (10, 0.0, 1.0, 36.8), (25, 0.0, 1.0, 29.4)])
def test_wenz_noise_matches_reference(f_khz, shipping, wind, db):
    assert wenz_noise_psd_db(f_khz, shipping, wind) == pytest.approx(db, abs=0.051)


def test_noise_in_band_adds_bandwidth():
    # 10 log10(4000 Hz) = 36.02 dB on top of the PSD
    assert noise_in_band_db(10, 4, 0.5, 5) == pytest.approx(
        wenz_noise_psd_db(10, 0.5, 5) + 10 * math.log10(4000))


@pytest.mark.parametrize(("f_khz", "expected"), [
    (10, [56.8, 51.7, 46.0, 42.2, 36.5]), (25, [61.9, 54.3, 43.7, 35.0, 19.4])])
def test_link_budget_snr_table(f_khz, expected):
    budget = LinkBudget(source_level_db=180, frequency_khz=f_khz, bandwidth_khz=4,
                        spreading=1.5, shipping=0.5, wind_mps=5)
    got = [budget.snr_db(d) for d in (500, 1000, 2000, 3000, 5000)]
    assert got == pytest.approx(expected, abs=0.051)


@pytest.mark.parametrize(("t", "s", "d", "c"), [
    (27, 35, 10, 1539.09), (10, 35, 10, 1489.97), (15, 35, 50, 1507.51), (4, 35, 1000, 1482.96)])
def test_mackenzie(t, s, d, c):
    assert mackenzie(t, s, d) == pytest.approx(c, abs=0.006)


def test_thorp_propagation_delay_and_clamped_loss():
    prop = ThorpPropagation(sound_speed=1500.0)
    assert prop.delay_s((0, 0, 0), (300, 400, 0)) == pytest.approx(500 / 1500, abs=1e-15)
    assert prop.path_loss_db((0, 0, 0), (0.5, 0, 0), 10) >= 0.0


def test_constant_speed_propagation_is_thorp_at_the_scenario_speed():
    # the model the scenario builds: delay d / c, loss k 10 log10 d + d/1000 a(f)
    water = ConstantSpeedPropagation(sound_speed=1480.0, spreading=2.0)
    a, b = (0.0, 0.0, -10.0), (600.0, 800.0, -10.0)  # 1000 m apart
    assert water.delay_s(a, b) == 1000.0 / 1480.0
    assert water.path_loss_db(a, b, 10.0) == pytest.approx(
        20.0 * 3.0 + 1.0 * thorp_absorption_db_per_km(10.0))
    assert ThorpPropagation(1480.0, 2.0).path_loss_db(a, b, 10.0) == water.path_loss_db(a, b, 10.0)


class _SlowWater:
    """A propagation model that is not straight rays: 1000 m/s plus half a second."""

    sound_speed = 1000.0

    def delay_s(self, a, b):
        return math.dist(a, b) / 1000.0 + 0.5

    def path_loss_db(self, a, b, frequency_khz):
        return 0.0


def test_channel_takes_its_delays_from_the_propagation_model():
    # two static nodes 500 m apart: auv1 sends at 0 s, 17 bytes at 100 B/s (0.17 s on air);
    # the model's delay is 500 / 1000 + 0.5 = 1 s, so the first bit arrives at 1 s
    s = scenario(agents={"list": [
        {"id": "auv1", "start": [0, 0, -10], "vehicle": "static", "broadcast_phase": 0.0},
        {"id": "auv2", "start": [300, 400, -10], "vehicle": "static", "broadcast_phase": 0.5}]},
        duration=0.4, comms={"header_bytes": 6})
    world = build_world(s)
    assert isinstance(world.channel.propagation, ConstantSpeedPropagation)
    assert world.channel.propagation.sound_speed == 1500.0
    world.channel.propagation = _SlowWater()
    sink = MemorySink()
    world.hooks.subscribe(sink)
    world.run()
    (rx,) = [r for r in sink.rxs if r.src == "auv1"]
    assert (rx.t_start, rx.delay_s, rx.dist_m) == (1.0, 1.0, 500.0)
    assert rx.t == pytest.approx(1.17)
