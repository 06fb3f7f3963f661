"""Propagation models (delay and path loss) and ambient noise, each in its own module."""

from acomms_sim.link.propagation.base import Propagation, distance_m
from acomms_sim.link.propagation.constant_speed import ConstantSpeedPropagation, ThorpPropagation
from acomms_sim.link.propagation.noise import noise_in_band_db, wenz_noise_psd_db
from acomms_sim.link.propagation.sound_speed import DEFAULT_SOUND_SPEED, mackenzie
from acomms_sim.link.propagation.thorp import thorp_absorption_db_per_km, thorp_path_loss_db

__all__ = [
    "DEFAULT_SOUND_SPEED",
    "ConstantSpeedPropagation",
    "Propagation",
    "ThorpPropagation",
    "distance_m",
    "mackenzie",
    "noise_in_band_db",
    "thorp_absorption_db_per_km",
    "thorp_path_loss_db",
    "wenz_noise_psd_db",
]
