"""The reader contract every raw format implements.

A reader is constructed from one manifest capture entry (already validated)
and the manifest folder.  It must be cheap to construct and to ``probe``:
``probe()`` reads headers/sidecars only, checks everything it can (file sizes
against the frame size, JSON keys, counters) and raises
:class:`FormatError` with one line naming the file and the fix.  Ingest
probes every capture before it writes anything, so all validation that does
not need the bulk samples belongs in ``probe``.

``read(part, start, stop)`` then streams frames ``[start, stop)`` of one
:class:`CellPart` (one radar's data in this capture), already converted to the
SPEC section 1 convention, as complex64.

FMCW blocks have shape ``(tx_config, frames, chirp, rx, sample)``; UWB blocks
``(slow_time, range_bin)`` on the frame-counter grid (NaN rows where frames
were dropped).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Protocol

import numpy as np


class FormatError(ValueError):
    """A raw file or option is inconsistent; the message is one line naming the file and the fix."""


@dataclass
class FmcwPart:
    """What one FMCW capture holds for one receiving radar (SPEC section 3 names).

    ``tx_weights`` is (tx_config, tx) for THIS radar's own elements (zeros where
    it is silent); ``tx_config_radar`` (tx_config,) holds indices into the
    manifest's radar list.  ``frame_valid`` and ``frame_time_s`` are (frame,).
    """

    radar: str
    n_frame: int
    n_tx_config: int
    n_chirp: int
    n_rx: int
    n_sample: int
    start_freq_hz: np.ndarray  # (tx_config,)
    slope_hz_per_s: float
    sample_rate_hz: float
    adc_start_s: float
    idle_s: float
    ramp_end_s: float
    tx_weights: np.ndarray  # (tx_config, tx) complex
    tx_config_radar: np.ndarray  # (tx_config,) int
    frame_valid: np.ndarray  # (frame,) bool
    frame_time_s: np.ndarray | None = None  # (frame,) float, NaN where unknown
    beam_azimuth_deg: np.ndarray | None = None  # (tx_config,)
    pose: dict[str, float] | None = None  # pose the files hold ({x, y, yaw_deg}); the manifest's wins
    extra_attrs: dict[str, Any] = field(default_factory=dict)
    stats: dict[str, int] = field(default_factory=dict)  # e.g. {"dropped_packets": 3}
    cell: tuple | None = None  # (pose, orientation_deg, trial) for formats that hold whole experiments


@dataclass
class UwbPart:
    """What one UWB capture holds (one radar), on the frame-counter grid."""

    radar: str
    n_slow_time: int
    n_range_bin: int
    fps_hz: float
    range_offset_m: float
    bin_length_m: float
    carrier_hz: float
    frame_counter: np.ndarray  # (slow_time,) int64, -1 where dropped
    frame_valid: np.ndarray  # (slow_time,) bool
    extra_attrs: dict[str, Any] = field(default_factory=dict)
    stats: dict[str, int] = field(default_factory=dict)
    cell: tuple | None = None  # (pose, orientation_deg, trial) for formats that hold whole experiments


Part = FmcwPart | UwbPart


class Reader(Protocol):
    """Constructed as ``Reader(capture, base_dir, radars)``.

    ``capture`` is a :class:`radarflow.schemas.manifest.Capture`, ``base_dir``
    the manifest folder, ``radars`` the manifest's radar list (for formats that
    hold every radar, in manifest order).
    """

    format: ClassVar[str]

    def sources(self) -> list[Path]:
        """Every file the capture consists of (for the ledger's size/mtime/sha256)."""

    def probe(self) -> list[Part]:
        """Validate headers and sizes; describe each radar's part.  No bulk reads."""

    def read(self, part: Part, start: int, stop: int) -> np.ndarray:
        """Frames ``[start, stop)`` of ``part`` as complex64 in SPEC section 1 form."""


@dataclass(frozen=True)
class ChirpParams:
    """FMCW chirp/profile parameters shared by the TI and MulDar writers (SI units).

    ``start_freq_hz`` is one value or one per tx_config.  Writers take IQ arrays
    in ADC counts (complex, already scaled to the int16 full scale the caller
    wants) and round/clip them to int16; readers return counts as complex64.
    """

    start_freq_hz: float | tuple[float, ...]
    slope_hz_per_s: float
    sample_rate_hz: float
    adc_start_s: float
    idle_s: float
    ramp_end_s: float
    frame_period_s: float = 0.1


def capture_options(capture: Any, allowed: tuple[str, ...] | list[str], fmt: str) -> dict[str, Any]:
    """The capture's ``options`` dict, refusing names the format does not know."""
    options = dict(capture.options or {})
    bad = sorted(set(options) - set(allowed))
    if bad:
        raise FormatError(f"capture {capture.path!r}: unknown {fmt} option(s) {bad}; valid: {', '.join(allowed)}")
    return options


def capture_radar(capture: Any, radars: Any) -> tuple[int, str]:
    """(index in the manifest's radar list, model) of the radar a single-radar capture names."""
    names = [r.name for r in radars]
    if capture.radar not in names:
        raise FormatError(f"capture {capture.path!r}: radar {capture.radar!r} is not in the manifest ({names})")
    index = names.index(capture.radar)
    return index, radars[index].model
