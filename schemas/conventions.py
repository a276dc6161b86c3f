"""SPEC section 1: units, frames, element tables and the signal models' constants.

Everything here is in SI units; angles are degrees at every interface (names
end in ``_deg``) and radians only inside functions.

Frames
------
* Global frame: 2-D, metres, right-handed; the reference radar sits at the
  origin looking along +y (``yaw_deg = 90``).
* Radar-local frame: origin at the model's reference point, +x along
  boresight, +y to the left seen from behind the radar.  Element positions are
  stored in this frame.
* ``orientation_deg`` (rotation SAR) is added to the pose's yaw.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

C = 299_792_458.0
"""Speed of light in vacuum, m/s."""

RadarModel = Literal["ti-awr2243-cascade", "ti-awr2243boost", "ti-awr1843boost", "xethru-x4m03"]
RADAR_MODELS: tuple[str, ...] = (
    "ti-awr2243-cascade",
    "ti-awr2243boost",
    "ti-awr1843boost",
    "xethru-x4m03",
)
FMCW_MODELS = RADAR_MODELS[:3]
UWB_MODELS = RADAR_MODELS[3:]

CASCADE_DESIGN_FREQ_HZ = 76.8e9
CASCADE_TX_AZ_INDEX = (11, 10, 9, 32, 28, 24, 20, 16, 12, 8, 4, 0)
"""TI's azimuth position index of TX1..TX12, units of lambda_d / 2."""
CASCADE_TX_ELEVATED = (True, True, True) + (False,) * 9
CASCADE_RX_AZ_INDEX = (11, 12, 13, 14, 50, 51, 52, 53, 46, 47, 48, 49, 0, 1, 2, 3)
"""RX1..RX16 in file order master | slave1 | slave2 | slave3."""
CASCADE_PHASE_STEP_DEG = 5.625
"""The cascade's 6-bit TX phase shifter resolution."""

BOOST_2243_PITCH_M = 1.9e-3
"""AWR2243BOOST RX pitch (74.81 mil), the public MulDar code's ``d``."""

AWR1843_DESIGN_FREQ_HZ = 77e9
"""Frequency at which the AWR1843BOOST's lambda/2 pitch is specified (assumed 77 GHz)."""

X4_CARRIER_HZ = 7.29e9
X4_BIN_LENGTH_M = 0.0514
X4_RANGE_OFFSET_M = 0.18
X4_FPS_HZ = 17.0


@dataclass(frozen=True)
class ElementTable:
    """Antenna elements of one radar model in its local frame (metres).

    Attributes
    ----------
    tx_pos, rx_pos : ndarray (n, 2)
        Element positions ``(x, y)`` in the radar-local frame.
    tx_elevated : ndarray (n_tx,) bool
        TX elements that sit off the azimuth plane (kept at their azimuth position).
    tx_names, rx_names : tuple of str
        Vendor names, in file order.
    """

    model: str
    tx_pos: np.ndarray
    rx_pos: np.ndarray
    tx_elevated: np.ndarray
    tx_names: tuple[str, ...]
    rx_names: tuple[str, ...]

    @property
    def n_tx(self) -> int:
        return len(self.tx_pos)

    @property
    def n_rx(self) -> int:
        return len(self.rx_pos)


def _xy(y: np.ndarray) -> np.ndarray:
    return np.stack([np.zeros_like(y), y], axis=-1)


def element_table(model: str, *, mirror_azimuth: bool = False) -> ElementTable:
    """Element table of ``model`` (SPEC section 1).

    Parameters
    ----------
    model : str
        One of :data:`RADAR_MODELS`.
    mirror_azimuth : bool
        Flip the sign of every local ``y`` (a cascade board mounted upside down).

    Examples
    --------
    >>> t = element_table("ti-awr2243-cascade")
    >>> t.n_tx, t.n_rx
    (12, 16)
    >>> round(float(t.rx_pos[12, 1] / (C / 76.8e9 / 2)), 1)   # RX13 has index 0
    26.5
    """
    if model == "ti-awr2243-cascade":
        half = C / CASCADE_DESIGN_FREQ_HZ / 2
        tx_y = -(np.asarray(CASCADE_TX_AZ_INDEX, float) - 16.0) * half
        rx_y = -(np.asarray(CASCADE_RX_AZ_INDEX, float) - 26.5) * half
        table = ElementTable(
            model,
            _xy(tx_y),
            _xy(rx_y),
            np.asarray(CASCADE_TX_ELEVATED),
            tuple(f"TX{i + 1}" for i in range(12)),
            tuple(f"RX{i + 1}" for i in range(16)),
        )
    elif model == "ti-awr2243boost":
        d = BOOST_2243_PITCH_M
        table = ElementTable(
            model,
            _xy(np.array([6 * d, 10 * d])),
            _xy(np.arange(4) * d),
            np.array([False, False]),
            ("TX0", "TX2"),
            ("RX0", "RX1", "RX2", "RX3"),
        )
    elif model == "ti-awr1843boost":
        lam = C / AWR1843_DESIGN_FREQ_HZ
        table = ElementTable(
            model,
            _xy(np.array([0.0, lam, 2 * lam])),
            _xy(np.arange(4) * lam / 2),
            np.array([False, True, False]),
            ("TX0", "TX1", "TX2"),
            ("RX0", "RX1", "RX2", "RX3"),
        )
    elif model == "xethru-x4m03":
        table = ElementTable(model, np.zeros((1, 2)), np.zeros((1, 2)), np.array([False]), ("TX",), ("RX",))
    else:
        raise ValueError(f"unknown radar model {model!r}; valid models: {', '.join(RADAR_MODELS)}")
    if mirror_azimuth:
        flip = np.array([1.0, -1.0])
        table = ElementTable(
            model, table.tx_pos * flip, table.rx_pos * flip, table.tx_elevated, table.tx_names, table.rx_names
        )
    return table


def local_to_global(xy_local: np.ndarray, pose_xy: np.ndarray, yaw_deg: float) -> np.ndarray:
    """Map local-frame points ``(..., 2)`` to the global frame for a pose ``(x, y, yaw_deg)``."""
    yaw = np.deg2rad(yaw_deg)
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    return np.asarray(xy_local, float) @ rot.T + np.asarray(pose_xy, float)


def global_to_local(xy_global: np.ndarray, pose_xy: np.ndarray, yaw_deg: float) -> np.ndarray:
    """Inverse of :func:`local_to_global`."""
    yaw = np.deg2rad(yaw_deg)
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    return (np.asarray(xy_global, float) - np.asarray(pose_xy, float)) @ rot


def fmcw_model(length_m: np.ndarray, t_n: np.ndarray, f0_hz: float, slope_hz_per_s: float) -> np.ndarray:
    """SPEC section 1 FMCW IF model ``exp(+j 2 pi (f_n tau - S tau^2 / 2))``.

    ``length_m`` (...,) path lengths, ``t_n`` (n,) sample times after ramp start;
    returns (..., n) complex128.
    """
    tau = np.asarray(length_m, float)[..., None] / C
    f_n = f0_hz + slope_hz_per_s * np.asarray(t_n, float)
    return np.exp(2j * np.pi * (f_n * tau - slope_hz_per_s * tau**2 / 2))


def centre_frequency_hz(f0_hz: float, slope_hz_per_s: float, adc_start_s: float, n_samples: int, fs_hz: float) -> float:
    """``f_c = f0 + S (t_adc + N / (2 fs))``: the centre of the sampled band (SPEC section 1)."""
    return f0_hz + slope_hz_per_s * (adc_start_s + n_samples / (2 * fs_hz))


def steering_weights(
    tx_y_m: np.ndarray, azimuth_deg: float, wavelength_m: float, *, phase_step_deg: float | None = None
) -> np.ndarray:
    """TX beam-steering weights ``exp(+j 2 pi y_t sin(theta) / lambda_c)`` (SPEC section 1).

    With ``phase_step_deg`` the phase is quantised to the phase shifter's steps.
    """
    phase = 2 * np.pi * np.asarray(tx_y_m, float) * np.sin(np.deg2rad(azimuth_deg)) / wavelength_m
    if phase_step_deg:
        step = np.deg2rad(phase_step_deg)
        phase = np.round(phase / step) * step
    return np.exp(1j * phase)
