"""Helpers shared by the FMCW scenario modules: ``--set`` parsing, chirps, seeds, manifest pieces."""

from __future__ import annotations

import zlib
from dataclasses import asdict
from typing import Any

import numpy as np

from radarflow.ops.fmcw_sim import FmcwChirp
from radarflow.schemas.scene import number_list


def opt_float(overrides: dict[str, str], key: str, default: float, *, lo: float | None = None, hi: float | None = None) -> float:
    """``--set key=value`` as a float (range-checked), else ``default``."""
    if key not in overrides:
        return float(default)
    try:
        v = float(overrides[key])
    except ValueError:
        raise ValueError(f"--set {key}={overrides[key]!r}: expected a number") from None
    if (lo is not None and v < lo) or (hi is not None and v > hi) or not np.isfinite(v):
        raise ValueError(f"--set {key}={overrides[key]!r}: must lie in [{lo}, {hi}]")
    return v


def opt_int(overrides: dict[str, str], key: str, default: int, *, lo: int = 0, hi: int | None = None) -> int:
    if key not in overrides:
        return int(default)
    try:
        v = int(overrides[key])
    except ValueError:
        raise ValueError(f"--set {key}={overrides[key]!r}: expected an integer") from None
    if v < lo or (hi is not None and v > hi):
        raise ValueError(f"--set {key}={overrides[key]!r}: must lie in [{lo}, {hi}]")
    return v


def opt_choice(overrides: dict[str, str], key: str, default: str, valid: tuple[str, ...]) -> str:
    v = overrides.get(key, default)
    if v not in valid:
        raise ValueError(f"--set {key}={v!r}: valid values are {', '.join(valid)}")
    return v


def opt_list(overrides: dict[str, str], key: str, default: list[float]) -> list[float]:
    """A comma-separated list of numbers, or ``start:stop:step`` (inclusive stop): :func:`radarflow.schemas.scene.number_list`."""
    if key not in overrides:
        return [float(v) for v in default]
    text = overrides[key].strip()
    try:
        return number_list(text)
    except ValueError as e:
        raise ValueError(f"--set {key}={text!r}: {e}") from None


COMMON_OPTIONS = {
    "frames": "frames per capture (default: Hydra 2, MULDAR 20)",
    "snr_db": "SNR (dB) of a 1 m^2 target at 1 m per sample; default 50",
    "max_order": "highest bounce order simulated, 1-3 (default: Hydra 3, MULDAR 2)",
}


def rng_for(seed: int, *keys: str) -> np.random.Generator:
    """A generator keyed by the seed and names, so trials are independent of each other's order."""
    return np.random.default_rng([int(seed) & 0xFFFFFFFF] + [zlib.crc32(k.encode()) for k in keys])


def chirp_kwargs(chirp: FmcwChirp, start_freq_hz: Any = None) -> dict:
    """The raw writers' ``ChirpParams`` fields of ``chirp`` (flows turn the dict into ``ChirpParams``)."""
    d = asdict(chirp)
    return {
        "start_freq_hz": d["start_freq_hz"] if start_freq_hz is None else start_freq_hz,
        "slope_hz_per_s": d["slope_hz_per_s"],
        "sample_rate_hz": d["sample_rate_hz"],
        "adc_start_s": d["adc_start_s"],
        "idle_s": d["idle_s"],
        "ramp_end_s": d["ramp_end_s"],
        "frame_period_s": d["frame_period_s"],
    }


def polar(r: float, az_deg: float) -> tuple[float, float]:
    """Global (x, y) of range ``r`` and local azimuth ``az_deg`` of the reference radar at the origin facing +y."""
    a = np.deg2rad(az_deg)
    return (float(-r * np.sin(a)), float(r * np.cos(a)))


def grid(xs: tuple[float, float], ys: tuple[float, float], step: float) -> list[tuple[float, float]]:
    """Grid points over ``[x0, x1] x [y0, y1]`` every ``step`` m (ends included), row-major in y then x."""
    gx = np.round(np.arange(xs[0], xs[1] + step / 2, step), 4)
    gy = np.round(np.arange(ys[0], ys[1] + step / 2, step), 4)
    return [(float(x), float(y)) for y in gy for x in gx]
