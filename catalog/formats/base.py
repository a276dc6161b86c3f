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


def _byte_entropy(b: np.ndarray) -> float:
    p = np.bincount(b, minlength=256) / max(len(b), 1)
    p = p[p > 0]
    return float(-(p * np.log2(p)).sum())


def byte_order_note(samples: np.ndarray, source: str) -> str | None:
    """A warning when little-endian int16 ADC ``samples`` look like big-endian data read the wrong way round.

    Raw ADC words of a real capture (noise plus echoes, well below full scale) keep their high byte
    within a few values of 0x00 / 0xFF, so its entropy is low (about 7 bits at 8 000 counts rms, 1-3
    bits at 100) while the low byte is near uniform (8 bits).  Read with the wrong byte order the two
    swap: the high byte becomes near uniform and the swapped words look like ADC data.  The test needs
    both (high byte >= 7.5 bits read as is, <= 6.5 bits swapped), so clipped data (high bytes 0x7F /
    0x80) and genuinely loud data do not trigger it.  A warning, not a refusal: nothing in the files
    records the byte order.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> adc = np.round(rng.normal(0, 300, 4096)).astype("<i2")
    >>> byte_order_note(adc, "cap.bin") is None
    True
    >>> byte_order_note(adc.byteswap(), "cap.bin")[:52]
    'cap.bin: the int16 samples look big-endian (their hi'
    """
    s = np.ascontiguousarray(samples, dtype="<i2").reshape(-1)
    if s.size < 1024:
        return None
    as_read = _byte_entropy(s.view(np.uint8)[1::2])  # the high byte of each little-endian word
    swapped = _byte_entropy(s.view(np.uint8)[0::2])  # what the high byte would be, the other way round
    if as_read >= 7.5 and swapped <= 6.5:
        return (f"{source}: the int16 samples look big-endian (their high bytes are near uniform, {as_read:.1f} bits, "
                f"their low bytes are not, {swapped:.1f} bits); TI captures are little-endian: if the file was "
                f"converted or written by other tools, byte-swap every 2-byte word")
    return None
