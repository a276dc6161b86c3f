"""Physical plausibility of the per-radar constants an ingest plan assembles (SPEC section 1 units).

The schema checks names, dims, dtypes and ``units`` strings; these checks catch numbers whose unit
string is right but whose values are not (a start frequency of ``77`` "Hz", a slope in MHz/us, element
positions in millimetres).  Such values ingest and later give metres of error or ask for tens of GiB.
Every format's reader hands over SI values, so the same bounds apply to the raw formats and to
``native`` files.  Each problem is one line naming the place, the value, the plausible range and,
where a unit slip explains the number, the likely cause and fix.

Bounds (generous on purpose: they refuse unit slips, not unusual but real configurations)
-----------------------------------------------------------------------------------------
* FMCW start frequency: the model's RF band (every FMCW model here is a TI 76-81 GHz chip) with a
  1 GHz margin.  Only the start is checked: a sweep that runs past the band's top (MulDar's public
  ``77.01e9``) stays the reader's warning.
* Slope: 0.01-300 MHz/us (TI profiles program up to ~266 MHz/us; TI's slope step, about
  0.048 MHz/us, is the smallest slope there is).  Down-chirps are refused: SPEC section 1's IF
  model is an up-chirp.
* Complex sample rate: 0.1-50 Msps (the TI digital output rates).
* ADC start 0-1 ms, idle 0-10 ms, ramp end 1 us-10 ms (TI profiles: microseconds to a few ms),
  and the samples ``adc_start_s + n_sample / sample_rate_hz`` must fit in the ramp.
* TX weights: a tx_config whose transmitting radar (``tx_config_radar``, -1 for none of the
  experiment's radars) has all-zero weights transmits nothing.
* Element positions: within 1 mm (about lambda/4 at 77 GHz: a larger error costs a beam more than
  90 degrees of phase at the edge of the field of view) of the model's element table, either sign of
  ``y`` (``mirror_azimuth``) and, for RX, any subset of the table's rows (a 1-3 RX DCA1000 capture).
* IR-UWB: bin length 1 mm-1 m (X4: 6.4 mm raw, 51.4 mm at its usual decimation), carrier
  2.1-11.6 GHz (the 3.1-10.6 GHz UWB band with a 1 GHz margin), 0.01-10 000 frames/s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from radarflow.schemas.conventions import FMCW_MODELS, element_table


@dataclass(frozen=True)
class Bound:
    """A plausible closed range for one constant, with the unit slips that explain values outside it."""

    lo: float
    hi: float
    shown: str  # the range in words, e.g. "0.1-50 Msps"
    si: str  # the SI unit the store holds
    slips: tuple[tuple[float, str], ...] = ()  # (factor to SI, the unit the number looks like)


FMCW_BAND_HZ = dict.fromkeys(FMCW_MODELS, (76e9, 81e9))
"""RF band per FMCW model: every model of SPEC section 1 is a TI 76-81 GHz chip."""
BAND_MARGIN_HZ = 1e9
_HZ_SLIPS = ((1e9, "GHz"), (1e6, "MHz"), (1e3, "kHz"))
_TIME_SLIPS = ((1e-6, "microseconds"), (1e-3, "milliseconds"), (1e-9, "nanoseconds"))
SLOPE = Bound(1e10, 3e14, "0.01-300 MHz/us (1e10-3e14 Hz/s)", "Hz/s", ((1e12, "MHz/us"), (1e9, "kHz/us")))
SAMPLE_RATE = Bound(1e5, 5e7, "0.1-50 Msps", "Hz", ((1e6, "Msps"), (1e3, "ksps")))
ADC_START = Bound(0.0, 1e-3, "0-1 ms", "seconds", _TIME_SLIPS)
IDLE = Bound(0.0, 10e-3, "0-10 ms", "seconds", _TIME_SLIPS)
RAMP_END = Bound(1e-6, 10e-3, "1 us-10 ms", "seconds", _TIME_SLIPS)
BIN_LENGTH = Bound(1e-3, 1.0, "1 mm-1 m", "metres", ((1e-3, "millimetres"), (1e-2, "centimetres")))
CARRIER = Bound(2.1e9, 11.6e9, "2.1-11.6 GHz (the 3.1-10.6 GHz UWB band with a 1 GHz margin)", "Hz", _HZ_SLIPS)
FPS = Bound(0.01, 1e4, "0.01-10000 frames/s", "Hz")
ELEMENT_TOL_M = 1e-3
"""How far a stored element position may sit from the model's table (see the module notes)."""


def out_of_bounds(where: str, value: float, bound: Bound) -> str | None:
    """One line when ``value`` is outside ``bound`` (with the unit slip that explains it, if one does).

    Examples
    --------
    >>> out_of_bounds("sample_rate_hz", 10.0, SAMPLE_RATE)
    'sample_rate_hz is 10, outside the plausible 0.1-50 Msps; it looks like Msps: store Hz'
    >>> out_of_bounds("sample_rate_hz", 10e6, SAMPLE_RATE) is None
    True
    """
    if np.isfinite(value) and bound.lo <= value <= bound.hi:
        return None
    msg = f"{where} is {float(value):.6g}, outside the plausible {bound.shown}"
    slip = next((u for f, u in bound.slips if value > 0 and bound.lo <= value * f <= bound.hi), None)
    if slip:
        return f"{msg}; it looks like {slip}: store {bound.si}"
    return f"{msg}; store {bound.si}"


def fmcw_chirp_errors(where: str, model: str, c: dict[str, np.ndarray], n_sample: int) -> list[str]:
    """Problems of one radar's chirp constants ``c`` (``start_freq_hz`` per tx_config, the scalars)."""
    errs = []
    lo, hi = FMCW_BAND_HZ.get(model, (76e9, 81e9))
    band = Bound(lo - BAND_MARGIN_HZ, hi + BAND_MARGIN_HZ,
                 f"{(lo - BAND_MARGIN_HZ) / 1e9:g}-{(hi + BAND_MARGIN_HZ) / 1e9:g} GHz (the {model} band "
                 f"{lo / 1e9:g}-{hi / 1e9:g} GHz with a {BAND_MARGIN_HZ / 1e9:g} GHz margin)", "Hz", _HZ_SLIPS)
    f0 = np.atleast_1d(np.asarray(c["start_freq_hz"], float))
    bad = [k for k, f in enumerate(f0) if not band.lo <= f <= band.hi]  # NaN is out too
    if bad:
        errs.append(out_of_bounds(f"{where} start_freq_hz[tx_config={bad[0]}]", f0[bad[0]], band))
    slope = float(c["slope_hz_per_s"])
    if slope <= 0:
        errs.append(f"{where} slope_hz_per_s is {slope:.6g}; radarflow needs an up-chirp (SPEC section 1's IF model), "
                    f"plausible {SLOPE.shown}: a negative value is usually a sign slip, store the slope in Hz/s")
    else:
        errs.append(out_of_bounds(f"{where} slope_hz_per_s", slope, SLOPE))
    for name, bound in (("sample_rate_hz", SAMPLE_RATE), ("adc_start_s", ADC_START), ("idle_s", IDLE),
                        ("ramp_end_s", RAMP_END)):
        errs.append(out_of_bounds(f"{where} {name}", float(c[name]), bound))
    errs = [e for e in errs if e]
    if not errs:
        errs += _sampling_window(where, c, n_sample)
    return errs


def _sampling_window(where: str, c: dict, n_sample: int) -> list[str]:
    fs, adc, ramp = float(c["sample_rate_hz"]), float(c["adc_start_s"]), float(c["ramp_end_s"])
    end = adc + n_sample / fs
    if end <= ramp * (1 + 1e-6):
        return []
    return [f"{where} samples until adc_start_s + n_sample / sample_rate_hz = {adc * 1e6:g} + {n_sample} / "
            f"{fs / 1e6:g} Msps = {end * 1e6:.4g} us, after ramp_end_s = {ramp * 1e6:.4g} us; the ADC samples during "
            f"the ramp: check sample_rate_hz (complex samples per second), the sample count and the times (seconds)"]


def tx_weight_errors(where: str, weights: np.ndarray, tx_config_radar: np.ndarray, names: Sequence[str],
                     captured: Sequence[bool]) -> list[str]:
    """A tx_config whose transmitting radar has all-zero weights (``weights``: radar, tx_config, tx).

    Only radars with a ``captured`` cell count: the others' weights are not known to the plan.
    """
    w = np.asarray(weights)[np.asarray(captured, bool)]
    if not np.any(w != 0):
        return [f"{where} tx_weights are all zero: no tx_config transmits; give each tx_config the weights of "
                f"the TX that were on (1 for a plain TDM slot, SPEC section 1)"]
    w = np.asarray(weights)
    for c, r in enumerate(np.asarray(tx_config_radar, int)):
        if 0 <= r < len(w) and captured[r] and not np.any(w[r, c] != 0):
            return [f"{where} tx_weights of radar {names[r]!r} in tx_config {c} are all zero, but tx_config_radar "
                    f"says it transmits there; give the weights of the TX that were on, or tx_config_radar -1 "
                    f"where no radar of the experiment transmits"]
    return []


def element_count_errors(where: str, radars: Sequence, n_tx: int, n_rx: int) -> list[str]:
    """A file's ``tx`` / ``rx`` sizes against its radars' models (``radars``: objects with name, model)."""
    tables = [(r, element_table(r.model)) for r in radars]
    want_tx = max(t.n_tx for _, t in tables)
    if n_tx != want_tx:
        r, t = max(tables, key=lambda x: x[1].n_tx)
        names = ", ".join(t.tx_names) if t.n_tx <= 4 else f"{t.tx_names[0]}..{t.tx_names[-1]}"
        return [f"{where} dimension 'tx' of tx_pos, tx_elevated and tx_weights has {n_tx} entries, but radar "
                f"{r.name!r} is model {r.model!r} with {t.n_tx} TX ({names}); fix radar_model or give those "
                f"variables {want_tx} TX rows"]
    for r, t in tables:
        if n_rx > t.n_rx:
            return [f"{where} dimension 'rx' of rx_pos and iq has {n_rx} entries, but radar {r.name!r} is model "
                    f"{r.model!r} with {t.n_rx} RX; fix radar_model or store that model's RX rows"]
    return []


def element_errors(where: str, model: str, rx_pos: np.ndarray, tx_pos: np.ndarray) -> list[str]:
    """Stored element positions (radar-local, m) against the model's table (SPEC section 1)."""
    table = element_table(model)
    rx, tx = np.asarray(rx_pos, float), np.asarray(tx_pos, float)
    pad = tx[table.n_tx:]
    tx = tx[: table.n_tx]
    if pad.size and np.abs(pad).max() > ELEMENT_TOL_M:
        return [f"{where} tx_pos rows {table.n_tx}.. are {pad.tolist()!r}, but model {model!r} has {table.n_tx} TX: "
                f"rows past them are padding and must be zero"]
    for sign in (1.0, -1.0):  # the table, or its mirror image (mirror_azimuth)
        flip = np.array([1.0, sign])
        if _matches(tx, table.tx_pos * flip, rx, table.rx_pos * flip):
            return []
    return [f"{where} element positions (rx_pos, tx_pos) are not the element table of model {model!r} (within "
            f"{ELEMENT_TOL_M * 1e3:g} mm, either sign of y): {_diagnose(table, rx, tx)}"]


def _matches(tx: np.ndarray, table_tx: np.ndarray, rx: np.ndarray, table_rx: np.ndarray) -> bool:
    """TX row by row; each RX row near a distinct table row (a capture may hold a subset of the RX)."""
    if not np.all(np.isfinite(tx)) or not np.all(np.isfinite(rx)):
        return False
    if tx.shape != table_tx.shape or np.linalg.norm(tx - table_tx, axis=-1).max(initial=0) > ELEMENT_TOL_M:
        return False
    if not len(rx):
        return True
    d = np.linalg.norm(rx[:, None] - table_rx[None], axis=-1)
    nearest = d.argmin(axis=1)
    return bool(d.min(axis=1).max() <= ELEMENT_TOL_M and len(set(nearest.tolist())) == len(rx))


def _diagnose(table, rx: np.ndarray, tx: np.ndarray) -> str:
    """Why the positions differ, in words: swapped axes, millimetres, another spacing."""
    both = np.concatenate([tx, rx]) if len(rx) == table.n_rx else tx
    ref = np.concatenate([table.tx_pos, table.rx_pos]) if len(rx) == table.n_rx else table.tx_pos
    span_x, span_y = np.ptp(both[:, 0]), np.ptp(both[:, 1])
    ref_span = max(np.ptp(ref[:, 1]), 1e-12)
    if span_x > 2 * ELEMENT_TOL_M and span_x > span_y:
        return (f"they spread {span_x * 1e3:.3g} mm along x (boresight) and {span_y * 1e3:.3g} mm along y; x and y look "
                f"swapped: store (x, y) with x along boresight and the elements along local y (SPEC section 1)")
    ratio = span_y / ref_span
    if 300 <= ratio <= 3000:
        return f"they span {span_y:.4g} m, {ratio:.4g} x the table's {ref_span:.4g} m; they look like millimetres: store metres"
    y, ty = both[:, 1], ref[:, 1]
    dev = np.abs(np.abs(y) - np.abs(ty)).max() if len(y) == len(ty) else float("nan")
    return (f"they span {span_y * 1e3:.4g} mm along y, {ratio:.3g} x the table's {ref_span * 1e3:.4g} mm"
            + (f" (largest difference {dev * 1e3:.3g} mm)" if np.isfinite(dev) else "")
            + "; store SPEC section 1's positions for this model (reference point and spacing) or give the "
              "board's model in radar_model")


def uwb_errors(where: str, c: dict[str, float]) -> list[str]:
    """Problems of one IR-UWB radar's constants (``bin_length_m``, ``carrier_hz``, ``fps_hz``)."""
    errs = [out_of_bounds(f"{where} {name}", float(c[name]), bound)
            for name, bound in (("bin_length_m", BIN_LENGTH), ("carrier_hz", CARRIER), ("fps_hz", FPS))]
    return [e for e in errs if e]
