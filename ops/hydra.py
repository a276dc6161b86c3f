"""Hydra: sequential single-, double- and triple-bounce detection (MobiCom 2024, section 4.3).

Entry point: :func:`hydra_localize` on one capture cell of the SPEC section 3
FMCW dataset, with every option in :class:`HydraParams`.

Pipeline (per TX configuration = transmit beam ``w_TX``; section 4.3.7):

1. **Single bounce** (4.3.1): ``|sigma_p|^2`` from eq. (4) over +-``fov_deg``,
   OS-CFAR, threshold ``0.5 x max TCR``, one detection per connected region,
   then *ghost zeroing*: of detections within ``ghost_azimuth_tol_deg`` of
   each other in azimuth only the nearest in range is kept.
2. **Double bounce** (4.3.2): ``(1/|S1|) sum_{p in S1} |sigma_{p;p'}|`` from
   eq. (9) over +-``fov_deg``; ``p'`` is excluded within
   ``exclusion_radius_m`` of every S1 point and inside the radar's TX main
   lobe (from the first nulls of the beam pattern, plus
   ``mainlobe_margin_deg``; for a beam sweep, the whole swept sector by
   default, see ``mainlobe_scope`` below).  Excluded cells are not evaluated
   and are left out of the CFAR training cells.
3. **Triple bounce** (4.3.3): ``(1/|S1 x S2'|) sum |sigma_{p;p'';p'}|`` from
   eq. (10) over 360 deg; ``p''`` excluded near S1 and S2; detections that the
   known paths' modelled leakage explains are dropped (below).
4. The detection set of every stage is the union over beams (detections
   closer than ``merge_radius_m`` merged, the strongest kept), capped at the
   ``cap`` strongest (the paper's ``|S_n| <= 6``), and is the anchor set of
   the next stage.  "Strongest" is by power for the single bounce
   (``single_merge_by``, below) and by TCR for the multi-bounce stages.

Interpretations and additions, written down (the figures quoted were measured before
``mainlobe_scope="sweep"`` became the default, i.e. per beam, unless the entry says otherwise):

* Anchors per beam: a beam uses the anchors it illuminates, i.e. whose
  far-field TX gain is within ``anchor_min_gain_db`` of the beam's peak (for
  one beam with a 2-lambda TX array this includes the grating lobes).
  Averaging over anchors a beam does not illuminate would only add noise.
* Triple-bounce receive anchors: ``S2' = S1 u S2`` by default
  (``triple_rx_anchors="s1+s2"``).  Section 5.2 / Fig. 11 counts the path
  radar -> C1 -> C3 -> C1 -> radar (``p' = p``, allowed by eq. 8's note),
  which ``S1 x S2`` alone would not contain; ``"s2"`` gives the literal
  ``S1 x S2``.
* Main lobe of a beam-swept capture (``mainlobe_scope``): 4.3.2 keeps
  ``p'`` "outside the radar's transmit main-lobe", and 4.3.7 runs every
  stage per beam.  With ``"sweep"`` (the default) the excluded main lobe is
  the swept sector, from the lowest first null to the highest over the
  sweep's beams (the paper's Theta, an interval): the double-bounce stage
  is for the objects beyond the radar's field of view, and every cell inside
  the sector is lit by some beam's main lobe, so an object there is stage 1's
  to find.  ``"beam"`` excludes only each beam's own lobe, the literal
  per-beam reading; a one-beam capture is the same either way.  Why
  ``"sweep"`` is the default (measured with ``reproduce hydra``): in the
  per-beam reading a reflector that one beam lights is a double-bounce
  "target" in the maps of the beams pointing elsewhere (radar -> anchor ->
  reflector -> radar is a true double-bounce path), and under the
  ``0.5 x max TCR`` threshold it silences the human.  Fig. 17 (double
  bounce, 18 sites): humans found within 0.5 m with 2 / 3 / 4 reflectors
  3 / 2 / 1 -> 6 / 5 / 3, with a +-40 / 60 deg sweep 4 / 6 -> 6 / 12.
  Fig. 12 (seeds 0-1): the fraction found within 0.5 m does not change in
  any setup; the double- and triple-bounce medians fall (1.69 -> 1.12 m,
  1.01 -> 0.88 m; held-out seeds 2-3: 1.35 -> 1.28 m, 0.75 -> 0.81 m)
  because the detections that miss now lie beyond the sector, on the
  humans' side, not because more humans are found.
* Further leakage suppression (the issue allows it), generalising
  "p' not in S1": the returns of objects already found spread along their
  iso-delay contours in the next stage's map, because that map resolves
  only range (triple) or range and receive angle (double).  In the
  double-bounce map of anchor ``p`` a known object ``q`` in S1 (``q = p``:
  the anchor's own single-bounce return, on the segment radar - p) lands
  where ``|p - p'| + |p'| = |p - q| + |q|``; in the triple-bounce map of pair
  ``(p, p')`` a known ``q`` in S1 u S2 (e.g. the circle of radar -> C1 -> C2
  -> C1 -> radar around C1, or the double-bounce return of S2 on the
  segment p - p') lands where ``|p - p''| + |p'' - p'| = |p - q| + |q - p'|``.
  Cells within ``iso_delay_exclusion_m`` (path length, default 0.3 m: the
  half-width of the Hann-windowed range main lobe, 2 c / B, of a 2 GHz
  chirp) of such a contour are excluded.  ``iso_delay_single_echoes=True``
  (off by default) adds, in anchor ``p``'s double-bounce map, the own echo
  of every other S1 object ``q`` (path ``2|q|``: where ``|p| + |p - p'| +
  |p'| = 2|q|``), which reaches the map through the receive sidelobes (in
  Fig. 17 with 2 reflectors the strongest cell of the map was the 2 m
  cylinder's echo seen via the 1 m one).  Measured 2026-12-20 with
  ``single_merge_by="power"``: Fig. 17(b), double bounce only, 2 / 3 / 4
  reflectors 0.91 / 0.96 / 1.20 -> 0.66 / 0.54 / 0.56 m (found within 0.5 m
  5 / 6 / 3 -> 7 / 9 / 9 of 18; seed 1, not used before: 0.92 / 0.92 / 1.28
  -> 0.62 / 0.54 / 1.02 m), the sweeps unchanged; but Fig. 12 held-out seeds
  2-3 lose 2 humans in double and triple bounce (setup 1, whose six wall
  points in S1 add 30 more bands to each beam's map), seeds 0-1 unchanged,
  and on the swept-sector test scene with triple-bounce data the human is
  lost (0.20 -> 0.70 m: its path is 0.33 m from a band, and the excluded
  cells leave the CFAR training, so a leakage cell next to the band wins).
  Mixed, so it is an option, not the default.
* Modelled single-bounce leakage (double bounce, ``leakage_factor``, default
  2, i.e. +3 dB of margin; ``0`` switches it off): a strong object in S1 also
  lights the double-bounce map next to itself, outside the iso-delay band
  above (its Hann range sidelobes times the receive pattern; a lone metal
  trashcan gave detections about 0.4 m from it, at +-9 deg, in nearly every
  trial of Fig. 12 setup 3).  The S1 objects' echoes (refined off the grid,
  :func:`refine_peak`, shared with the triple-bounce test below) are fitted to
  each beam's data by least squares (:func:`known_paths_basis` without S2
  paths, :func:`known_paths_model`) and imaged with eq. 9 at the beam's
  detections; a detection below ``leakage_factor`` times that predicted power
  is leakage.  By default (``leakage_drops="report"``, since 2026-12-21,
  eighth session) it is only left out of the reported detections: S2, the
  anchor set of stage 3, stays the paper's, because dropping those detections
  from S2 as well (``leakage_drops="anchors"``, the earlier behaviour of
  ``leakage_factor > 0``) moved the triple bounce (harness, Fig. 12 setups
  1-3 and Figs. 9 / 11, seeds 0-1, 95 targets: triple median 0.63 -> 0.69 m,
  p90 1.99 -> 2.63 m; the removed detections had been stage-3 anchors whose
  circles passed near a human).  Measured with ``"report"`` on the same 95
  targets: double-bounce precision 0.25 -> 0.33, every median and the
  triple-bounce figures unchanged (the double-bounce p90 3.47 -> 3.72 m: a
  leakage detection had been some targets' nearest one); held-out open rooms
  (48 targets, seed 0) double-bounce precision 0.32 -> 0.35, triple 0.31 ->
  0.31, errors unchanged; Fig. 17 medians unchanged.  The maps do not change.
* Known-path leakage (triple bounce, ``triple_leakage_factor``, default 2, i.e.
  +3 dB of margin, chosen before measuring; ``0`` switches it off): the
  triple-bounce map resolves only path length, so the double-bounce paths
  of the humans and objects already in S2 (radar -> a -> x -> radar and
  radar -> x -> a -> radar, a in S1) light it wherever a pair's path length
  matches theirs, and the ``0.5 x max TCR`` rule then reports those cells.
  Per beam, the S1 objects (refined off the grid, :func:`refine_peak`, in the
  beam that lights each most) and those double-bounce paths are fitted to the
  data by least squares with exact per-element lengths
  (:func:`known_paths_basis`, :func:`known_paths_model`), the fitted data are
  imaged with eq. 10 at the beam's triple-bounce detections, and a detection
  below ``triple_leakage_factor`` times that predicted power is dropped.  The
  maps are unchanged.  Measured 2026-12-21 (seventh session, ``reproduce
  hydra``; setup 3 with the harness): Fig. 12, seeds 0-1, triple-bounce precision
  0.13 -> 0.23 (setup 3: 0.27 / 0.21 -> 0.47 / 0.39), the triple-bounce
  median 0.65 -> 0.68 m (one staircase target, 0.47 -> 1.06 m: a detection
  0.47 m from the human, not within 0.3 m, had been such a leakage cell);
  held-out open rooms (96 targets) triple-bounce precision 0.21 -> 0.30 with
  every error unchanged; Figs. 9 and 11 unchanged; Fig. 17 unchanged
  but for 1 reflector, all orders, 0.20 -> 0.19 m.  Modelling
  the S1 echoes alone (without the S2 double-bounce paths) changed nothing,
  so the leakage is the double-bounce paths'.
* Receive-sidelobe suppression (double bounce): the map resolves angle with
  the receive array only, and the cascade's receive array is sparse
  (SPEC section 1), so a strong double-bounce object repeats at the receive
  pattern's sidelobes (about 9-10 deg away) along its ellipse.  A detection
  whose power is below ``rx_sidelobe_factor`` (default 2, +3 dB of margin)
  times the far-field receive sidelobe level of a stronger detection at
  that angular offset is dropped (``0`` switches this off).
* Power floor: a cell is a candidate only when its power is within
  ``power_floor_db`` (default -6 dB) of the map's strongest cell, and the
  ``0.5 x max TCR`` threshold is taken over the candidates.  Without it the
  TCR favours weak higher-order ghosts in empty regions (median clutter at
  the noise floor) over the wanted peak, whose neighbourhood holds its own
  receive-array sidelobes.  ``power_floor_db=-300`` gives the paper's plain
  rule.
* Where a detection sits (``peak_location``, default ``auto``): the paper's
  OS-CFAR peak, the largest TCR of each region above the threshold, for the
  cascade; the region's largest power where the receive array's main lobe is
  wider than the CFAR guard window (single-chip radars), whose TCR peaks on
  the lobe's flank (:func:`peak_location_for` gives the rule and the figures).
* Threshold reference: sections 4.3.1-4.3.2 put the threshold at "0.5 x the
  maximum TCR of all (single-, double-bounce) reflectivities" and 4.3.7 runs
  each stage per beam, then takes the union.  Default
  ``cfar_threshold_scope="beam"``: the maximum of the beam's own map.
  ``"sweep"`` takes the maximum over all the stage's maps of the sweep.  On
  ``reproduce hydra --quick`` the sweep reading was worse (median errors
  single / double / triple 2.89 / 2.18 / 1.02 m against 2.67 / 1.16 / 0.70 m;
  precision double 0.33 against 0.24, triple 0.08 both), because a beam that
  sees a strong reflector then silences the weaker beams whose anchors reach
  the target.
* Window: the IF vectors are Hann-windowed by default (``window``): the
  range sidelobes of a rectangular window (-13 dB, decaying as 1/k) of the
  single-bounce returns, 30-40 dB above triple-bounce paths, otherwise
  swamp the triple-bounce map.  The maps are then the SPEC section 1 sums
  of the windowed vector ``h[n] y[n]``; ``window="none"`` gives the plain
  sum of SPEC section 1.
* Background: with an empty-scene capture the multi-bounce stages use
  background-subtracted data (``background_stages``), as the paper does for
  Fig. 10; stage 1 keeps the raw data so the reflectors stay visible as
  anchors.
* Aliased cells (``max_beat_fraction``, default 1.0): a cell whose longest
  modelled path over the stage's anchors (pairs) beats at or above
  ``max_beat_fraction x fs`` is not evaluated and not used as CFAR training.
  Complex sampling at ``fs`` folds such a beat onto one ``c fs / S`` of path
  shorter (30.4 m for the Hydra chirp), so the matched filter there correlates
  with strong short-range returns: in the 360 deg triple-bounce map the far
  cells behind the radar (path up to ~33 m via an anchor at 4 m) otherwise
  became detections with some of the largest TCRs of the map.  The physical
  IF low-pass (0.9 fs on the AWR complex1x path, as simulated) removes real
  paths that long anyway.  On ``reproduce hydra --quick`` this moved the
  triple-bounce median from 0.70 to 0.655 m; single and double bounce were
  unchanged there (with those scenes' anchors within 4.5 m their paths stay
  under ~25 m on the 8 m grid; a farther anchor can reach the limit in the
  double bounce too, and the mask applies to every stage).  ``None`` switches
  it off.
* Merging: detections of one stage closer than ``merge_radius_m`` (default
  0.5 m) are one object (over beams and within a beam).
* Which of them is kept (single bounce, ``single_merge_by``, default
  ``"power"``; section 4.3.7 only says "union"): over a beam sweep one
  object is seen by many beams, and the beams that do not light it show its
  receive-sidelobe repeats (the sparse receive array, about 11 deg away at 1
  m). A repeat sits in a quiet part of its beam's map, so its TCR can exceed
  the object's own (Fig. 17, 2 reflectors: the 1 m cylinder at 73 dB TCR,
  102 dB power, against its repeat at +9 deg, 76 dB TCR, 75 dB power), and
  merging by TCR put the repeats into S1 instead of the cylinder. TCR is
  relative to each beam's own clutter and does not compare across beams;
  power is the matched filter's estimate, largest at the object in the beam
  that lights it best. ``"tcr"`` gives the previous rule. Measured with the
  full ``reproduce hydra`` scenes, TCR -> power: Fig. 12 (seeds 0-1)
  triple-bounce median 0.88 -> 0.65 m, humans found within 0.5 m 31 -> 34 of
  90 (the 3 in setup 1), double bounce 1.12 -> 1.13 m (setup 1, seed 0
  alone: 1.12 -> 1.53 m); held-out seeds 2-3 exactly unchanged (0.81 m);
  Fig. 17(b), orders <= 3, 2 / 3 / 4 reflectors 0.82 / 0.69 / 1.17 -> 0.62 /
  0.55 / 0.38 m, double bounce only 0.84 / 0.84 / 1.39 -> 0.91 / 0.96 / 1.20
  m; Fig. 10 2.30 -> 1.55 m; Fig. 17(c), +-40 deg sweep: double 1.08 -> 0.92
  m, orders <= 3 0.35 -> 0.39 m, the other sweeps unchanged; Figs. 9 and 11
  unchanged. The multi-bounce stages keep TCR: merging them by power too was
  no better (Fig. 12 setup 3 and Fig. 10 worse).
* Baseline (section 5.1): single-bounce detections of eq. (4) over main and
  side lobes, with ghost zeroing but without the cap, variant ``baseline``.
* TCR maps of several beams are combined by the per-cell maximum.
* TDM-MIMO captures (every ``tx_config`` drives one transmitter: a single-chip
  radar over the DCA1000, the cascade in MIMO mode): by default
  (``tx_combine="auto"``) the configurations of one chirp are one beam whose
  matched filters are summed before the magnitude (:func:`_coherent`): eqs. 4,
  9 and 10 over the virtual array, SPEC section 1's sum taken over every
  (configuration, rx, sample), each configuration with its own ``1 / W``.  The
  paper's model (eq. 7) is one TX weight vector per beam; for TDM the
  configurations are the MIMO code, and imaging them apart (``"beams"``, the
  union of section 4.3.7) resolves angle with the receive array alone (16
  sparse elements on the cascade, 4 on the AWR1843) and adds its grating lobes
  to S1.  A TDM beam has a flat TX pattern: no main lobe, so the double-bounce
  stage excludes nothing but the S1 neighbourhoods; every anchor counts as lit.
  The leakage fits are per configuration (each its own amplitudes) and imaged
  coherently.  TX-beamformed captures are unchanged (each configuration its own
  beam; the Fig. 12 harness errors and precisions bit-equal before and after).
  The OS-CFAR window and guard are in grid cells, sized for the cascade's ~1.3
  deg beam; on a small array use a coarser ``azimuth_step_deg`` (AWR1843, a
  cylinder at 1.9 m: 0.23 m off at 1 deg, 0.10 m at 3 deg).
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from typing import Literal

import numba as nb
import numpy as np
import pydantic
import xarray as xr

from radarflow.ops import metrics as _metrics
from radarflow.ops.cfar import clutter_map, peaks, tcr_map, threshold_mask
from radarflow.ops.detections import AlgorithmResult, Detection
from radarflow.ops.multibounce import (
    Chirp,
    Elements,
    PolarGrid,
    double_bounce,
    model_vectors,
    path_lengths,
    single_bounce,
    single_bounce_beams,
    triple_bounce,
)
from radarflow.ops.range import cell_if_vectors, window_taps
from radarflow.schemas.conventions import C, centre_frequency_hz, local_to_global

VARIANTS: dict[str, int] = {"single-bounce": 1, "double-bounce": 2, "triple-bounce": 3}
BASELINE = "baseline"


class HydraParams(pydantic.BaseModel, extra="forbid"):
    """Every option of :func:`hydra_localize`, with the paper's values as defaults."""

    range_min_m: float = pydantic.Field(0.3, gt=0)
    range_max_m: float = pydantic.Field(8.0, gt=0)
    range_step_m: float = pydantic.Field(0.06, gt=0)
    azimuth_step_deg: float = pydantic.Field(1.0, gt=0, le=10)
    fov_deg: float = pydantic.Field(90.0, gt=0, le=180, description="single/double maps cover +-fov_deg")
    window: Literal["none", "hann", "hamming", "blackman"] = "hann"
    cfar_window: int = 17
    cfar_guard: int = 7
    cfar_threshold: float = pydantic.Field(0.5, gt=0, le=1)
    cfar_scale: Literal["linear", "db"] = "linear"
    cfar_threshold_scope: Literal["beam", "sweep"] = "beam"
    power_floor_db: float = pydantic.Field(-6.0, le=0)
    peak_location: Literal["auto", "tcr", "power"] = pydantic.Field(
        "auto", description="where a detected region (connected cells above the CFAR threshold) puts its detection: "
                            "its largest TCR (the paper's OS-CFAR peak) or its largest power; auto: power where the "
                            "receive array's main lobe is wider than the CFAR guard window (single-chip radars), "
                            "else TCR (see peak_location_for)")
    max_order: int = pydantic.Field(3, ge=1, le=3)
    cap: int = pydantic.Field(6, ge=1, description="at most this many detections in each stage's set (S1, S2, S3; "
                                                  "the paper's |S_n| <= 6), the strongest; the baseline is not capped")
    ghost_azimuth_tol_deg: float = pydantic.Field(1.0, ge=0)
    exclusion_radius_m: float = pydantic.Field(0.3, ge=0)
    mainlobe_margin_deg: float = pydantic.Field(0.0, ge=0)
    mainlobe_scope: Literal["sweep", "beam"] = pydantic.Field(
        "sweep", description="double bounce: exclude the swept sector of all beams' main lobes, or each beam's own")
    anchor_min_gain_db: float = pydantic.Field(-6.0, le=0)
    max_beat_fraction: float | None = pydantic.Field(
        1.0, gt=0, le=1, description="cells whose modelled beat on some anchor (pair) is at or above this fraction "
                                     "of the complex sample rate are not evaluated (they alias); None: off")
    merge_radius_m: float = pydantic.Field(0.5, ge=0)
    single_merge_by: Literal["power", "tcr"] = pydantic.Field(
        "power", description="single bounce: of detections closer than merge_radius_m keep the one with the larger "
                             "power (default) or TCR; the cap keeps the strongest by the same key")
    rx_sidelobe_factor: float = pydantic.Field(2.0, ge=0)
    leakage_factor: float = pydantic.Field(
        2.0, ge=0, description="double bounce: a detection whose power is below this factor x the power that the "
                               "S1 objects' own single-bounce echoes, fitted and modelled, give at that cell is "
                               "leakage (see leakage_drops); 0: off")
    leakage_drops: Literal["report", "anchors"] = pydantic.Field(
        "report", description="double bounce: a leakage detection is left out of the reported detections only and "
                              "stays in S2, stage 3's anchor set, as the paper's pipeline has it (report), or is "
                              "dropped from S2 as well (anchors)")
    triple_leakage_factor: float = pydantic.Field(
        2.0, ge=0, description="triple bounce: drop a detection whose power is below this factor x the power that "
                               "the known paths (S1 echoes, S2 double-bounce paths), fitted and modelled, give at "
                               "that cell; 0: off")
    iso_delay_exclusion_m: float = pydantic.Field(0.3, ge=0)
    iso_delay_single_echoes: bool = pydantic.Field(
        False, description="double bounce: also exclude the iso-delay contours of every S1 object's own echo, "
                           "not only the anchor's (off by default: see the module docstring)")
    triple_rx_anchors: Literal["s1+s2", "s2"] = "s1+s2"
    use_background: bool = True
    background_stages: Literal["multi-bounce", "all"] = "multi-bounce"
    tx_configs: list[int] | None = None
    tx_combine: Literal["auto", "beams", "coherent"] = pydantic.Field(
        "auto", description="beams: image each tx_config as its own beam and take the union (section 4.3.7); "
                            "coherent: sum the matched filters of every tx_config of one chirp before the "
                            "magnitude (a TDM-MIMO virtual array); auto: coherent when every tx_config drives "
                            "exactly one transmitter (TDM), beams otherwise")
    method: Literal["fast", "exact"] = "fast"
    upsample: int = pydantic.Field(8, ge=2, le=64)
    beam_maps: bool = pydantic.Field(
        False, description="also write each beam's power maps (power_<stage>_beam: beam, range, azimuth), so that "
                           "a stored map can be checked beam by beam against the anchors attr")

    @pydantic.model_validator(mode="after")
    def _ranges(self) -> HydraParams:
        if self.range_max_m <= self.range_min_m:
            raise ValueError(f"range_max_m={self.range_max_m!r} must exceed range_min_m={self.range_min_m!r}")
        if self.cfar_window % 2 != 1 or self.cfar_guard % 2 != 1 or not 1 <= self.cfar_guard < self.cfar_window:
            raise ValueError(
                f"cfar_window={self.cfar_window!r}, cfar_guard={self.cfar_guard!r}: both must be odd, with "
                f"1 <= cfar_guard < cfar_window (the paper's 17 and 7)"
            )
        return self


@dataclass
class _Det:
    """A detection in the radar-local frame."""

    xy: np.ndarray
    tcr: float
    azimuth_deg: float
    range_m: float
    power: float = 0.0
    reported: bool = True  # False: a double-bounce detection the known-path test explains (leakage_drops)


@dataclass
class _Beam:
    """One beam of the sweep: one TX configuration, or (``tx_combine="coherent"``) every TDM configuration of one
    chirp, whose matched filters are summed before the magnitude (:func:`_coherent`)."""

    configs: tuple[int, ...]
    wrows: np.ndarray  # (C, T): the TX weights of each configuration
    chirp: Chirp
    wavelength_m: float
    mainlobe_deg: tuple[float, float]  # (inf, -inf): no main lobe (a flat pattern: one element per configuration)
    peak_gain: float

    @property
    def config(self) -> int:
        """The first configuration: the beam's key."""
        return self.configs[0]

    @property
    def weights(self) -> np.ndarray:
        """The TX weights (T,) of a one-configuration beam."""
        if len(self.configs) != 1:
            raise ValueError(f"beam of configurations {self.configs}: use wrows, the weights of each")
        return self.wrows[0]


def _gain(beam: _Beam, tx_pos: np.ndarray, azimuth_deg: np.ndarray) -> np.ndarray:
    """The beam's far-field TX amplitude pattern: its configuration's :func:`beam_pattern`, or the root of the
    summed power patterns of configurations combined coherently."""
    g = [beam_pattern(w, tx_pos, beam.wavelength_m, azimuth_deg) for w in beam.wrows]
    return g[0] if len(g) == 1 else np.sqrt(np.sum(np.square(g), axis=0))


def _coherent(fn, y, beam: _Beam, *args, **kwargs) -> np.ndarray:
    """A matched filter ``fn(y_c, w_c, ...)`` (linear in the data) summed over the beam's configurations.

    For TDM MIMO this is SPEC section 1's sum extended over the configurations: every (configuration, rx,
    sample) term of the virtual array, each configuration normalised by its own ``1 / W``.  ``y`` is indexed
    by configuration (the (tx_config, rx, sample) array, or a dict of fitted data)."""
    out = fn(y[beam.configs[0]], beam.wrows[0], *args, **kwargs)
    for c, w in zip(beam.configs[1:], beam.wrows[1:]):
        out = out + fn(y[c], w, *args, **kwargs)
    return out


def _anchor_mean(fn, y, beam: _Beam, *args, **kwargs) -> np.ndarray:
    """The paper's average over anchors (pairs) ``(1/K) sum_k |sigma_k|`` of eq. 9 or 10 (``fn``), each
    ``sigma_k`` summed over the beam's configurations first (:func:`_coherent`)."""
    if len(beam.configs) == 1:
        return fn(y[beam.config], beam.wrows[0], *args, average=True, **kwargs)
    return np.abs(_coherent(fn, y, beam, *args, average=False, **kwargs)).mean(axis=0)


# ----------------------------------------------------------------------------- geometry helpers


def beam_pattern(weights: np.ndarray, tx_pos: np.ndarray, wavelength_m: float, azimuth_deg: np.ndarray) -> np.ndarray:
    """Far-field TX amplitude pattern ``|sum_t w_t exp(-j 2 pi (x_t cos a + y_t sin a) / lambda)|``.

    Examples
    --------
    >>> pos = np.array([[0.0, 0.0], [0.0, 0.002]])
    >>> beam_pattern(np.ones(2), pos, 0.004, np.array([0.0, 90.0])).round(6)
    array([2., 0.])
    """
    a = np.deg2rad(np.asarray(azimuth_deg, float))
    proj = tx_pos[:, 0, None] * np.cos(a)[None] + tx_pos[:, 1, None] * np.sin(a)[None]
    return np.abs(np.asarray(weights, complex) @ np.exp(-2j * np.pi * proj / wavelength_m))


def mainlobe(weights: np.ndarray, tx_pos: np.ndarray, wavelength_m: float,
             beam_azimuth_deg: float | None = None) -> tuple[float, float]:
    """Azimuth interval (deg) between the first nulls around the beam's peak (or ``beam_azimuth_deg``)."""
    return _mainlobe_of(beam_pattern(weights, tx_pos, wavelength_m, _PATTERN_AZ), beam_azimuth_deg)


_PATTERN_AZ = np.arange(-90.0, 90.0001, 0.1)  # deg, the grid on which beam patterns are evaluated


def _mainlobe_of(g: np.ndarray, beam_azimuth_deg: float | None) -> tuple[float, float]:
    """:func:`mainlobe` from the pattern ``g`` on ``_PATTERN_AZ``."""
    az = _PATTERN_AZ
    if beam_azimuth_deg is None:  # of equal grating lobes the one nearest boresight
        top = np.flatnonzero(g >= g.max() * (1 - 1e-9))
        i = int(top[np.argmin(np.abs(az[top]))])
    else:
        near = np.abs(az - beam_azimuth_deg) <= 5.0
        i = int(np.flatnonzero(near)[np.argmax(g[near])])
    lo = i
    while lo > 0 and g[lo - 1] < g[lo]:
        lo -= 1
    hi = i
    while hi < len(g) - 1 and g[hi + 1] < g[hi]:
        hi += 1
    return float(az[lo]), float(az[hi])


def _beams(cell: xr.Dataset, params: HydraParams, elements: Elements) -> list[_Beam]:
    w_all = np.asarray(cell["tx_weights"].transpose("tx_config", "tx").values, complex)
    configs = list(range(w_all.shape[0])) if params.tx_configs is None else list(params.tx_configs)
    bad = [c for c in configs if not 0 <= c < w_all.shape[0]]
    if bad:
        raise ValueError(f"tx_configs {bad!r} do not exist; the cell has tx_config 0..{w_all.shape[0] - 1}")
    n_s = cell.sizes["sample"]
    s, fs, t_adc = (float(cell[v]) for v in ("slope_hz_per_s", "sample_rate_hz", "adc_start_s"))
    f0s = np.atleast_1d(np.asarray(cell["start_freq_hz"].values, float))
    beam_az = np.asarray(cell["beam_azimuth_deg"].values, float) if "beam_azimuth_deg" in cell else None
    beams = []
    for c in configs:
        if not np.any(np.abs(w_all[c]) > 0):
            continue
        f0 = float(f0s[c] if f0s.size > 1 else f0s[0])
        lam = C / centre_frequency_hz(f0, s, t_adc, n_s, fs)
        beams.append(_Beam((c,), w_all[c][None], Chirp(f0, s, fs, t_adc, n_s), lam, (0.0, 0.0), 0.0))
    if not beams:
        raise ValueError(f"no transmitting configuration among tx_configs {configs!r} (all weights zero)")
    tdm = len(beams) > 1 and all(np.count_nonzero(np.abs(b.wrows[0]) > 0) == 1 for b in beams)
    if params.tx_combine == "coherent" or (params.tx_combine == "auto" and tdm):
        groups = {}
        for b in beams:
            groups.setdefault(b.chirp, []).append(b)
        beams = [_Beam(tuple(b.config for b in g), np.concatenate([b.wrows for b in g]), g[0].chirp, g[0].wavelength_m,
                       (0.0, 0.0), 0.0) for g in groups.values()]
    for b in beams:
        g = _gain(b, elements.tx_pos, _PATTERN_AZ)
        b.peak_gain = float(g.max())
        if g.max() - g.min() <= 1e-9 * g.max():  # one element per configuration: no beam, nothing to exclude
            b.mainlobe_deg = (math.inf, -math.inf)
        else:
            b.mainlobe_deg = _mainlobe_of(g, None if beam_az is None or len(b.configs) > 1 else float(beam_az[b.config]))
    return beams


def _grid(params: HydraParams) -> tuple[PolarGrid, np.ndarray]:
    n_az = int(round(360.0 / params.azimuth_step_deg))
    az = -180.0 + params.azimuth_step_deg * np.arange(n_az)
    rg = PolarGrid.regular(params.range_min_m, params.range_max_m, params.range_step_m, 0, 0, 1).range_m
    grid = PolarGrid(rg, az)
    fov_cols = np.abs(az) <= params.fov_deg + 1e-9
    return grid, fov_cols


# ----------------------------------------------------------------------------- detection helpers


def peak_location_for(elements: Elements, wavelength_m: float, params: HydraParams) -> Literal["tcr", "power"]:
    """``peak_location="auto"``: ``"power"`` where the receive array's main lobe is wider than the CFAR guard.

    The OS-CFAR clutter of a cell is the median outside the ``cfar_guard`` x ``cfar_guard`` guard window.  When
    a point's main lobe is wider than that window in azimuth, the lobe itself is the clutter of its own
    centre, and the TCR peaks on the lobe's flank: on a 4-RX AWR1843 (first nulls at +-42 deg) simulated
    points at 1.5-3 m came out 0.16-0.75 m off at ``azimuth_step_deg=3`` (an outside review's own captures:
    0.26 m), 0.06-0.08 m at the region's largest power.  On the cascade (16 RX over 26.6 wavelengths: first
    nulls at +-2.2 deg, inside the 7-cell guard at 1 deg) the paper's TCR peak is kept: the power peak there
    moved the Fig. 12 double-bounce median 1.13 -> 1.36 m and Fig. 11's C3 0.15 -> 0.31 m (full
    ``reproduce hydra``, 2026-12-21).

    The lobe is the first-null width ``2 asin(lambda / D)`` of the receive aperture ``D`` (the span of
    ``rx_pos`` across boresight), against ``cfar_guard x azimuth_step_deg``.
    """
    span = float(np.ptp(elements.rx_pos[:, 1])) if len(elements.rx_pos) > 1 else 0.0
    lobe_deg = 180.0 if span <= wavelength_m else 2 * np.degrees(np.arcsin(wavelength_m / span))
    return "power" if lobe_deg > params.cfar_guard * params.azimuth_step_deg else "tcr"


def _detect(maps: list[tuple[np.ndarray, np.ndarray]], params: HydraParams, wrap: bool,
            grid: PolarGrid, cols: np.ndarray) -> list[tuple[np.ndarray, list[_Det]]]:
    """OS-CFAR of every beam's ``(power, valid)`` map of one stage: ``(tcr, detections)`` per map.

    The threshold is ``cfar_threshold`` x the maximum eligible TCR of the map itself
    (``cfar_threshold_scope="beam"``) or of all the stage's maps of the sweep (``"sweep"``).
    """
    tcrs, eligible = [], []
    for power, valid in maps:
        clutter = clutter_map(power, window=params.cfar_window, guard=params.cfar_guard, wrap=wrap, valid=valid)
        tcr = tcr_map(np.where(valid, power, np.nan), clutter, scale=params.cfar_scale)
        top = np.max(power[valid]) if valid.any() else 0.0
        strong = valid & (power >= top * 10 ** (params.power_floor_db / 10))
        tcrs.append(tcr)
        eligible.append(np.where(strong, tcr, np.nan))
    sweep_top = None
    if params.cfar_threshold_scope == "sweep" and eligible:
        tops = [np.nanmax(e) for e in eligible if np.isfinite(e).any()]
        sweep_top = max(tops) if tops else None
    az = grid.azimuth_deg[cols]
    out = []
    for (power, _), tcr, elig in zip(maps, tcrs, eligible):
        mask = threshold_mask(elig, params.cfar_threshold, top=sweep_top)
        dets = []
        at = power if params.peak_location == "power" else None
        for i, j, t in peaks(tcr, mask, wrap=wrap, at=at):  # pixel centres of the peaks only (as PolarGrid.xy)
            r, a = float(grid.range_m[i]), float(az[j])
            xy = np.array([r * np.cos(np.deg2rad(a)), r * np.sin(np.deg2rad(a))])
            dets.append(_Det(xy, t, a, r, float(power[i, j])))
        out.append((tcr, dets))
    return out


def _rx_sidelobe_filter(dets: list[_Det], rx_pos: np.ndarray, wavelength_m: float, factor: float) -> list[_Det]:
    """Drop detections weaker than ``factor`` x what the receive array's sidelobe of a stronger one gives.

    The double-bounce map has receive-only angular resolution (eq. 9), and the
    cascade's receive array is sparse, so a strong double-bounce object
    repeats at the receive pattern's high sidelobes along its iso-delay
    ellipse.  Far-field receive power pattern ``|AF(sin a - sin b)|^2 / R^2``.
    """
    kept: list[_Det] = []
    for d in sorted(dets, key=lambda d: -d.power):
        ghost = False
        for k in kept:
            du = np.sin(np.deg2rad(d.azimuth_deg)) - np.sin(np.deg2rad(k.azimuth_deg))
            g = abs(np.exp(2j * np.pi * rx_pos[:, 1] * du / wavelength_m).sum()) ** 2 / len(rx_pos) ** 2
            if d.power < factor * g * k.power:
                ghost = True
                break
        if not ghost:
            kept.append(d)
    return kept


def _ghost_zero(dets: list[_Det], tol_deg: float) -> list[_Det]:
    """Keep, per azimuth (within ``tol_deg``), only the nearest detection (section 4.3.1)."""
    kept: list[_Det] = []
    for d in sorted(dets, key=lambda d: d.range_m):
        if all(abs((d.azimuth_deg - k.azimuth_deg + 180) % 360 - 180) > tol_deg for k in kept):
            kept.append(d)
    return kept


def _merge(dets: list[_Det], radius_m: float, cap: int | None, by: Literal["tcr", "power"] = "tcr") -> list[_Det]:
    """Union over beams: strongest (by ``by``) first, drop any within ``radius_m`` of a kept one, keep ``cap``."""
    kept: list[_Det] = []
    kept_xy = np.empty((0, 2))
    for d in sorted(dets, key=(lambda d: -d.power) if by == "power" else (lambda d: -d.tcr)):
        if cap is not None and len(kept) >= cap:
            break
        if not len(kept_xy) or np.min(np.hypot(*(kept_xy - d.xy).T)) > radius_m:
            kept.append(d)
            kept_xy = np.vstack([kept_xy, d.xy])
    return kept


def _far_from(xy: np.ndarray, points: list[np.ndarray], radius_m: float) -> np.ndarray:
    ok = np.ones(xy.shape[:-1], bool)
    for p in points:
        ok &= np.hypot(xy[..., 0] - p[0], xy[..., 1] - p[1]) >= radius_m
    return ok


@nb.njit(parallel=True, fastmath=True, cache=True)
def _iso_delay_kernel(px, py, anc, ia, ib, known, delta, out):
    """``out[i]`` = no pair ``k`` has ``| |anc[ia[k]] - x_i| + |x_i - anc[ib[k]]| - known[k, q] | < delta``.

    Blocks of 64 cells with the cell loop innermost (it vectorises); distances
    to the distinct anchors are computed once per cell (a few square roots
    instead of two per pair).  The comparisons are exact.
    """
    n_a = anc.shape[0]
    n_p = px.size
    blk = 64
    for b0 in nb.prange((n_p + blk - 1) // blk):
        p0 = b0 * blk
        n = min(n_p, p0 + blk) - p0
        d = np.empty((n_a, blk))
        bad = np.zeros(blk, np.bool_)
        for a in range(n_a):
            for j in range(n):
                d[a, j] = math.sqrt((px[p0 + j] - anc[a, 0]) ** 2 + (py[p0 + j] - anc[a, 1]) ** 2)
        for k in range(ia.size):
            da = d[ia[k]]
            db = d[ib[k]]
            for q in range(known.shape[1]):
                kq = known[k, q]
                for j in range(n):
                    bad[j] |= abs(da[j] + db[j] - kq) < delta
        for j in range(n):
            out[p0 + j] = not bad[j]


def _iso_delay_ok(xy: np.ndarray, pa: np.ndarray, pb: np.ndarray, known: np.ndarray, delta: float) -> np.ndarray:
    """Cells ``x`` with ``| |a_k - x| + |x - b_k| - known[k, q] | >= delta`` for every anchor pair k and known q."""
    flat = xy.reshape(-1, 2)
    out = np.empty(len(flat), bool)
    pa, pb = np.asarray(pa, float).reshape(-1, 2), np.asarray(pb, float).reshape(-1, 2)
    anc, inv = np.unique(np.concatenate([pa, pb]), axis=0, return_inverse=True)
    inv = np.asarray(inv, np.int64).ravel()
    _iso_delay_kernel(np.ascontiguousarray(flat[:, 0]), np.ascontiguousarray(flat[:, 1]), np.ascontiguousarray(anc),
                      np.ascontiguousarray(inv[: len(pa)]), np.ascontiguousarray(inv[len(pa):]),
                      np.asarray(known, float).reshape(len(pa), -1), float(delta), out)
    return out.reshape(xy.shape[:-1])


def _in_passband(xy: np.ndarray, first: np.ndarray, last: np.ndarray, chirp: Chirp,
                 fraction: float | None, cache: dict | None = None) -> np.ndarray:
    """Cells whose longest modelled path beats below ``fraction x fs`` (see ``max_beat_fraction``).

    The path of a cell ``x`` on anchors ``(p, q)`` is ``|p| + |p - x| + |x - q| + |q|``
    (``p = q = 0`` for the single bounce's ``2 |x|``, ``q = 0`` for the double
    bounce); its beat is ``S path / c``.  Complex sampling at ``fs`` folds a beat
    ``f >= fs`` onto ``f - fs``, so the matched filter of such a cell correlates
    with the returns of paths ``c fs / S`` shorter (30.4 m for the Hydra chirp):
    the triple-bounce map's far cells behind the radar otherwise pick up the
    strong short-range returns.  The maximum over all pairs ``first x last``
    separates into ``max_p (|p| + |p - x|) + max_q (|x - q| + |q|)``.
    Element offsets from the array centre (a few cm) are ignored.  ``cache``
    (one dict per stage and grid) keeps ``|a| + |a - x|`` per anchor ``a``.
    """
    if fraction is None:
        return np.ones(xy.shape[:-1], bool)
    l_max = fraction * chirp.sample_rate_hz * C / chirp.slope_hz_per_s
    cache = {} if cache is None else cache

    def leg(a: np.ndarray) -> np.ndarray:
        key = (float(a[0]), float(a[1]))
        if key not in cache:
            cache[key] = np.hypot(*a) + np.hypot(xy[..., 0] - a[0], xy[..., 1] - a[1])
        return cache[key]

    def longest(anchors: np.ndarray) -> np.ndarray:
        return np.max([leg(a) for a in np.asarray(anchors, float).reshape(-1, 2)], axis=0)

    return longest(first) + longest(last) < l_max


def _illuminated(beam: _Beam, anchors: list[_Det], tx_pos: np.ndarray, min_gain_db: float) -> list[_Det]:
    if not anchors:
        return []
    peak = beam.peak_gain
    g = _gain(beam, tx_pos, np.array([a.azimuth_deg for a in anchors]))
    return [a for a, gi in zip(anchors, g) if 20 * np.log10(max(gi, 1e-300) / peak) >= min_gain_db]


# ----------------------------------------------------------------------------- the stages


def _stage_single(ys, beams, elements, grid, cols, params, record: dict):
    xy = grid.xy()[:, cols]
    valid = np.ones(xy.shape[:-1], bool)
    tcrs, dets = [], []
    sigmas = {}
    for chirp in dict.fromkeys(b.chirp for b in beams):  # the configurations of one chirp in one multi-beam call
        cfgs = [(b, c, w) for b in beams if b.chirp == chirp for c, w in zip(b.configs, b.wrows)]
        maps = single_bounce_beams(np.stack([ys[c] for _, c, _ in cfgs]), np.stack([w for _, _, w in cfgs]),
                                   elements, chirp, xy, method=params.method, upsample=params.upsample)
        for (b, _, _), m in zip(cfgs, maps):  # a beam of several configurations: their sum (_coherent)
            sigmas[b.config] = m if b.config not in sigmas else sigmas[b.config] + m
    powers = [np.abs(sigmas[b.config]) ** 2 for b in beams]
    zero = np.zeros((1, 2))
    valids = {c: valid & _in_passband(xy, zero, zero, c, params.max_beat_fraction) for c in {b.chirp for b in beams}}
    maps = [(p, valids[b.chirp]) for p, b in zip(powers, beams)]
    for b, power, (tcr, d) in zip(beams, powers, _detect(maps, params, params.fov_deg >= 180, grid, cols)):
        tcrs.append((tcr, power))
        record.setdefault(b.configs, {})["single-bounce"] = power
        dets += _ghost_zero(d, params.ghost_azimuth_tol_deg)
    return tcrs, dets


def _stage_double(ym, beams, elements, grid, cols, params, s1, q1, record: dict):
    xy = grid.xy()[:, cols]
    az = grid.azimuth_deg[cols]
    tcrs, dets, done = [], [], []
    basis: dict = {}  # per chirp: the S1 echoes' per-element model (leakage test), shared by the beams
    far = _far_from(xy, [a.xy for a in s1], params.exclusion_radius_m)  # the same for every beam
    iso: dict[tuple, np.ndarray] = {}
    legs: dict = {}  # |a| + |a - x| per anchor, shared by the passband masks of the beams
    sector = (min(b.mainlobe_deg[0] for b in beams), max(b.mainlobe_deg[1] for b in beams))
    for b in beams:
        anchors = _illuminated(b, s1, elements.tx_pos, params.anchor_min_gain_db)
        if not anchors:
            continue
        lo, hi = sector if params.mainlobe_scope == "sweep" else b.mainlobe_deg
        outside = (az < lo - params.mainlobe_margin_deg) | (az > hi + params.mainlobe_margin_deg)
        key = (b.chirp, *np.round(np.ravel([a.xy for a in anchors]), 9))
        if key not in iso:  # beams that illuminate the same anchors share the mask
            # |a - x| + |x| of the known returns: radar -> a -> q -> radar, and (iso_delay_single_echoes) each S1
            # object's own echo radar -> q -> radar seen through anchor a (q = a is in the first list already)
            known = [[np.hypot(*(a.xy - q.xy)) + np.hypot(*q.xy) for q in s1] for a in anchors]
            if params.iso_delay_single_echoes:
                known = [k + [2 * np.hypot(*q.xy) - np.hypot(*a.xy) for q in s1 if q is not a] for k, a in zip(known, anchors)]
            known = np.array(known)
            pa = np.array([a.xy for a in anchors])
            iso[key] = far & _iso_delay_ok(xy, pa, np.zeros((len(anchors), 2)), known, params.iso_delay_exclusion_m)
            iso[key] &= _in_passband(xy, pa, np.zeros((1, 2)), b.chirp, params.max_beat_fraction, legs)
        valid = iso[key] & outside[None, :]
        power = np.full(valid.shape, np.nan)
        if valid.any():
            mag = _anchor_mean(double_bounce, ym, b, elements, b.chirp, xy[valid], np.array([a.xy for a in anchors]),
                               method=params.method, upsample=params.upsample)
            power[valid] = mag**2
        done.append((b, power, valid, anchors))
        rec = record.setdefault(b.configs, {}).setdefault("anchors", {})
        rec["double_bounce"] = [a.xy.tolist() for a in anchors]
        if math.isfinite(lo):  # the azimuths this beam's double-bounce map leaves out (none for a flat pattern)
            rec["double_bounce_excluded_deg"] = [lo - params.mainlobe_margin_deg, hi + params.mainlobe_margin_deg]
    found = _detect([(np.nan_to_num(p), v) for _, p, v, _ in done], params, params.fov_deg >= 180, grid, cols)
    for (b, power, _, anchors), (tcr, d) in zip(done, found):
        tcrs.append((tcr, power))
        record[b.configs]["double-bounce"] = power
        if params.rx_sidelobe_factor > 0:
            d = _rx_sidelobe_filter(d, elements.rx_pos, b.wavelength_m, params.rx_sidelobe_factor)
        if params.leakage_factor > 0 and d:
            if b.chirp not in basis:
                basis[b.chirp] = known_paths_basis(q1(), np.empty((0, 2)), elements, b.chirp)
            d = _leakage_test(d, ym, b, elements, anchors, basis[b.chirp], params)
        dets += d
    return tcrs, dets


def _single_models(xy: np.ndarray, weights: np.ndarray, elements: Elements, chirp: Chirp) -> np.ndarray:
    """SPEC section 1 IF vectors of unit point echoes at ``xy`` (Q, 2): (Q, R, W)."""
    return model_vectors(path_lengths(xy, elements), weights, chirp)


def refine_peak(y: np.ndarray, weights: np.ndarray, elements: Elements, chirp: Chirp, xy: np.ndarray,
                range_step_m: float, azimuth_step_deg: float, *, levels: int = 3, n: int = 5,
                norm: Literal["exact", "centre"] = "exact") -> np.ndarray:
    """The point near ``xy`` (local frame) that best fits a point echo, off the grid.

    Maximises the normalised eq. 4 output ``|sigma(q)| / ||m_q||`` (exact twin; the unnormalised map
    also carries the TX pattern's gain towards ``q``, which pulls its peak off a point by a few tenths of a
    degree).  ``norm="centre"`` takes ``||m_q||`` from the TX array factor at the band centre,
    ``|sum_t w_t exp(+j 2 pi |t - q| / lambda_c)|`` (every receive element and sample has the same
    magnitude up to the band's spread of frequencies): T complex exponentials per point instead of the
    T x R x W of the exact norm over the model vectors.

    ``levels`` rounds of an ``n x n`` polar search around the current best, each spanning one grid cell
    (``range_step_m`` x ``azimuth_step_deg``) of the previous round's spacing.

    ``y`` (C, R, W) with ``weights`` (C, T) fits configurations combined coherently (TDM MIMO): the sum of
    their eq. 4 outputs over the root of their summed squared norms.
    """
    rows = np.asarray(weights, complex).reshape(-1, np.shape(weights)[-1])
    ys = np.asarray(y).reshape(len(rows), *np.shape(y)[-2:])

    def size_of(pts, w):  # ||m_q|| of one configuration
        if norm == "exact":
            return np.sqrt((np.abs(_single_models(pts, w, elements, chirp)) ** 2).sum(axis=(1, 2)))
        d = np.hypot(*(pts[:, None, :] - elements.tx_pos[None]).transpose(2, 0, 1))  # (P, T)
        return np.abs(np.exp(2j * np.pi * d / (C / chirp.ref_freq_hz)) @ w)

    def fit(pts):
        if len(rows) == 1:
            return np.abs(single_bounce(ys[0], rows[0], elements, chirp, pts, method="exact")) / size_of(pts, rows[0])
        sig = sum(single_bounce(yc, w, elements, chirp, pts, method="exact") for yc, w in zip(ys, rows))
        return np.abs(sig) / np.sqrt(sum(size_of(pts, w) ** 2 for w in rows))

    r0, a0 = float(np.hypot(*xy)), float(np.arctan2(xy[1], xy[0]))
    dr, da = range_step_m, np.deg2rad(azimuth_step_deg)
    best = (r0, a0)
    for _ in range(levels):
        rr, aa = np.meshgrid(best[0] + np.linspace(-dr, dr, n) / 2, best[1] + np.linspace(-da, da, n) / 2, indexing="ij")
        pts = np.stack([rr * np.cos(aa), rr * np.sin(aa)], -1).reshape(-1, 2)
        k = int(np.argmax(fit(pts)))
        best = (float(rr.ravel()[k]), float(aa.ravel()[k]))
        dr, da = dr / (n - 1) * 2, da / (n - 1) * 2
    return np.array([best[0] * np.cos(best[1]), best[0] * np.sin(best[1])])


def _known_fit(y: np.ndarray, beam: _Beam, basis: np.ndarray, params: HydraParams) -> dict[int, np.ndarray]:
    """:func:`known_paths_model` of each of the beam's configurations (its own amplitudes per configuration)."""
    taps = window_taps(params.window, beam.chirp.n_sample)
    return {c: known_paths_model(y[c], w, basis, taps) for c, w in zip(beam.configs, beam.wrows)}


def _leakage_test(dets: list[_Det], y: np.ndarray, beam: _Beam, elements: Elements, anchors: list[_Det],
                  basis: np.ndarray, params: HydraParams) -> list[_Det]:
    """Mark or drop the double-bounce detections that the S1 objects' own single-bounce echoes explain.

    The S1 echoes (``basis``: :func:`known_paths_basis` of the refined S1 points, no S2 paths) are fitted
    to the beam's data by least squares (:func:`known_paths_model`) and the fit is imaged with eq. 9,
    averaged over the beam's anchors, at the detections.  A detection whose power is below
    ``leakage_factor`` x that predicted power is a range/receive sidelobe of a known object, not a
    double-bounce path: ``leakage_drops="report"`` keeps it (``reported=False``, it stays in S2),
    ``"anchors"`` drops it.
    """
    y_known = _known_fit(y, beam, basis, params)
    # the exact twin at these few points: on the 13-beam benchmark capture its 7 calls took 24.8 ms against the
    # fast kernel's 28.3 ms (whose per-call set-up builds every anchor's range profiles), same decisions
    leak = _anchor_mean(double_bounce, y_known, beam, elements, beam.chirp, np.array([d.xy for d in dets]),
                        np.array([a.xy for a in anchors]), method="exact") ** 2
    ok = [d.power >= params.leakage_factor * lk for d, lk in zip(dets, leak)]
    if params.leakage_drops == "anchors":
        return [d for d, k in zip(dets, ok) if k]
    for d, k in zip(dets, ok):
        d.reported = bool(k)
    return dets


def _refined_s1(ym, beams: list[_Beam], elements: Elements, s1: list[_Det], params: HydraParams) -> np.ndarray:
    """S1 positions refined off the grid (:func:`refine_peak`), each in the beam that lights it most: (Q, 2)."""
    out = []
    az = np.array([a.azimuth_deg for a in s1])
    gain = np.array([_gain(b, elements.tx_pos, az) / b.peak_gain for b in beams])
    for a, g in zip(s1, gain.T):
        b = beams[int(np.argmax(g))]
        out.append(refine_peak(ym[list(b.configs)], b.wrows, elements, b.chirp, a.xy, params.range_step_m,
                               params.azimuth_step_deg, norm="centre"))
    return np.array(out).reshape(-1, 2)


def known_paths_basis(q1: np.ndarray, s2: np.ndarray, elements: Elements, chirp: Chirp) -> np.ndarray:
    """Per-element SPEC section 1 IF model of the paths the first two stages explain: (K, T, R, W).

    The paths are the S1 objects' own echoes (radar -> q -> radar, q in ``q1``) and, for every S2
    object ``x`` and S1 object ``a``, the double-bounce paths radar -> a -> x -> radar and
    radar -> x -> a -> radar, with exact per-element lengths (:func:`path_lengths`).
    """
    legs = [path_lengths(q1, elements)]
    for x in s2:
        for a in q1:
            legs.append(path_lengths(x[None], elements, tx_anchor=a))
            legs.append(path_lengths(x[None], elements, rx_anchor=a))
    # fmcw_model's exp(+j 2 pi (f_n tau - S tau^2 / 2)) with f_n = f_first + S n / fs, evaluated as
    # z0 * dz^n by running products instead of one complex exp per sample (3x faster on the Fig. 17 sweep),
    # in two levels, n = B a + b: dz^b (b < B) and z0 dz^(B a) are short running products, and their outer
    # product is one complex multiply per sample (one running product over all W samples, a sequential cumprod,
    # took 75 ms for the two bases of the 13-beam benchmark flow, against 8-10 ms, profiled).  The products of
    # <= 2 sqrt(W) unit phasors drift by ~1e-15; test_hydra checks the basis against fmcw_model.
    tau = np.concatenate(legs, 0) / C
    n = chirp.n_sample
    blk = max(1, math.isqrt(n))
    n_blk = -(-n // blk)
    z0 = np.exp(2j * np.pi * (chirp.first_freq_hz * tau - chirp.slope_hz_per_s * tau**2 / 2))
    dz = np.exp(2j * np.pi * chirp.slope_hz_per_s * tau / chirp.sample_rate_hz)
    low = np.empty((*tau.shape, blk), complex)
    low[..., 0] = 1.0
    low[..., 1:] = dz[..., None]
    low = np.cumprod(low, axis=-1)  # dz^b
    high = np.empty((*tau.shape, n_blk), complex)
    high[..., 0] = z0
    high[..., 1:] = (low[..., -1] * dz)[..., None]  # dz^B
    high = np.cumprod(high, axis=-1)  # z0 dz^(B a)
    return np.ascontiguousarray((high[..., :, None] * low[..., None, :]).reshape(*tau.shape, n_blk * blk)[..., :n])


def known_paths_model(y: np.ndarray, weights: np.ndarray, basis: np.ndarray, taps: np.ndarray) -> np.ndarray:
    """The least-squares fit of ``y`` (R, W) by the known paths of ``basis`` (K, T, R, W), beam ``weights``.

    Each path k gives the windowed IF vectors ``taps_n sum_t w_t model_n(L[k, t, r])`` (SPEC section 1,
    the TX weights of section 1); their complex amplitudes are the least-squares solution over every
    (rx, sample), and the return value is the fitted data ``sum_k alpha_k m_k`` (R, W).
    """
    k, t, r, w = basis.shape
    # the (K, R W, T) view of the contiguous basis times the weights: one strided matrix-vector product per path
    # (tensordot over axis 1 first copied the whole basis to move that axis; a (T) @ (K, T, R W) broadcast
    # took 8.1 ms against this 4.3 ms for K = 78, T = 12, R W = 4096)
    a = basis.reshape(k, t, r * w).transpose(0, 2, 1) @ np.asarray(weights, complex)
    a = (a.reshape(k, r, w) * taps).reshape(k, r * w)
    # the normal equations (K x K, K <= |S1| (1 + 2 |S2|)) instead of an SVD of the (R W x K) matrix, which took
    # most of the filter's time; lstsq on the small system still handles paths that coincide (rank deficiency)
    alpha = np.linalg.lstsq(a.conj() @ a.T, a.conj() @ np.asarray(y).reshape(-1), rcond=1e-10)[0]
    return (alpha @ a).reshape(np.shape(y))


def _stage_triple(ym, beams, elements, grid, params, s1, s2, q1, record: dict):
    xy = grid.xy()
    cols = np.ones(len(grid.azimuth_deg), bool)
    rx_side = s2 + s1 if params.triple_rx_anchors == "s1+s2" else s2
    tcrs, dets, done = [], [], []
    far = _far_from(xy, [a.xy for a in s1 + s2], params.exclusion_radius_m)  # the same for every beam
    iso: dict[tuple, np.ndarray] = {}
    legs: dict = {}  # |a| + |a - x| per anchor, shared by the passband masks of the beams
    for b in beams:
        tx_side = _illuminated(b, s1, elements.tx_pos, params.anchor_min_gain_db)
        pairs = [(p.xy, q.xy) for p in tx_side for q in rx_side]
        if not pairs:
            continue
        key = (b.chirp, *np.round(np.ravel(pairs), 9))
        if key not in iso:  # beams that illuminate the same anchors share the mask
            known = np.array([[np.hypot(*(p - k.xy)) + np.hypot(*(k.xy - q)) for k in s1 + s2] for p, q in pairs])
            iso[key] = far & _iso_delay_ok(xy, np.array([p for p, _ in pairs]), np.array([q for _, q in pairs]),
                                           known, params.iso_delay_exclusion_m)
            iso[key] &= _in_passband(xy, np.array([p.xy for p in tx_side]), np.array([q.xy for q in rx_side]),
                                     b.chirp, params.max_beat_fraction, legs)
        valid = iso[key]
        power = np.full(valid.shape, np.nan)
        if valid.any():
            mag = _anchor_mean(triple_bounce, ym, b, elements, b.chirp, xy[valid], np.array(pairs),
                               method=params.method, upsample=params.upsample)
            power[valid] = mag**2
        done.append((b, power, valid, pairs))
        record.setdefault(b.configs, {}).setdefault("anchors", {})["triple_bounce"] = [[p.tolist(), q.tolist()]
                                                                                      for p, q in pairs]
    found = _detect([(np.nan_to_num(p), v) for _, p, v, _ in done], params, True, grid, cols)
    basis: dict = {}  # per chirp: the known paths' per-element model, shared by the beams
    for (b, power, _, pairs), (tcr, d) in zip(done, found):
        tcrs.append((tcr, power))
        record[b.configs]["triple-bounce"] = power
        if params.triple_leakage_factor > 0 and d:
            if b.chirp not in basis:
                basis[b.chirp] = known_paths_basis(q1(), np.array([x.xy for x in s2]).reshape(-1, 2), elements,
                                                   b.chirp)
            y_known = _known_fit(ym, b, basis[b.chirp], params)
            leak = _anchor_mean(triple_bounce, y_known, b, elements, b.chirp, np.array([x.xy for x in d]),
                                np.array(pairs), method=params.method, upsample=params.upsample) ** 2
            d = [x for x, lk in zip(d, leak) if x.power >= params.triple_leakage_factor * lk]
        dets += d
    return tcrs, dets


def _combine(tcrs, shape, cols) -> tuple[np.ndarray, np.ndarray]:
    tcr_full = np.full(shape, np.nan)
    pow_full = np.full(shape, np.nan)
    if tcrs:
        # fmax ignores NaN and leaves all-NaN cells NaN without nanmax's RuntimeWarning (silencing that with
        # warnings.catch_warnings is not thread-safe, and the units run on dask's threads)
        tcr_full[:, cols] = np.fmax.reduce(np.stack([t for t, _ in tcrs]), axis=0)
        pow_full[:, cols] = np.fmax.reduce(np.stack([p for _, p in tcrs]), axis=0)
    return tcr_full, pow_full


def _load_small(cell: xr.Dataset, background: xr.Dataset | None) -> tuple[xr.Dataset, xr.Dataset | None]:
    """Load every variable but ``iq`` of the cell (and its background): one load per dataset.

    The chirp, array and pose variables are tiny but each ``.values`` of a
    lazy one is a separate zarr read (and scheduler call when dask-backed);
    ``iq`` stays lazy and is reduced by :func:`radarflow.ops.range.cell_if_vectors`.
    """
    parts = [d for d in (cell, background) if d is not None]
    small = [d.drop_vars("iq", errors="ignore").load() for d in parts]  # one compute per dataset
    loaded = [d.assign({k: v.variable for k, v in sm.data_vars.items()}) for d, sm in zip(parts, small)]
    return loaded[0], (loaded[1] if background is not None else None)


def hydra_localize(cell: xr.Dataset, params: HydraParams, *, background: xr.Dataset | None = None) -> AlgorithmResult:
    """Hydra's sequential multi-bounce localisation of one capture cell.

    Parameters
    ----------
    cell : Dataset
        ``ds.sel(radar=r, pose=p, orientation=o, trial=t)`` of the SPEC
        section 3 FMCW dataset (numpy or dask backed): ``iq(tx_config, frame,
        chirp, rx, sample)``, ``frame_valid``, ``tx_weights``, ``tx_pos``,
        ``rx_pos``, chirp variables, ``pose_xy``, ``pose_yaw_deg`` and the
        ``orientation`` coordinate (added to the yaw).
    params : HydraParams
    background : Dataset, optional
        The empty-scene cell of the same radar, pose and orientation.

    Returns
    -------
    AlgorithmResult
        ``detections`` in the global frame, variants ``single-bounce``,
        ``double-bounce``, ``triple-bounce`` (each detection once, by the
        stage that found it) and ``baseline``; ``maps`` with
        ``tcr_<variant>`` and ``power_<variant>`` (range, azimuth) on the
        full-circle grid, NaN where a stage did not evaluate; ``extra`` with
        the local-frame detection sets.

    Notes
    -----
    Section 4.3, eqs. (4), (9), (10); see the module docstring for every
    interpretation.
    """
    cell, background = _load_small(cell, background)
    elements = Elements(np.asarray(cell["tx_pos"].transpose("tx", "xy").values, float),
                        np.asarray(cell["rx_pos"].transpose("rx", "xy").values, float))
    beams = _beams(cell, params, elements)
    if params.peak_location == "auto":
        params = params.model_copy(update={"peak_location": peak_location_for(elements, beams[0].wavelength_m, params)})
    y, y_bg = cell_if_vectors(cell, window=params.window, background=background if params.use_background else None)
    ym = y if y_bg is None else y - y_bg
    ys = ym if (y_bg is not None and params.background_stages == "all") else y
    grid, fov_cols = _grid(params)
    shape = grid.shape

    used: dict[tuple, dict] = {}  # per beam: its power maps and the anchors (pairs) eqs. 9 and 10 averaged over
    tcr1, d1 = _stage_single(ys, beams, elements, grid, fov_cols, params, used)
    baseline = _merge(d1, params.merge_radius_m, None, params.single_merge_by)
    s1 = _merge(d1, params.merge_radius_m, params.cap, params.single_merge_by)
    maps = {"single-bounce": _combine(tcr1, shape, fov_cols)}
    s2: list[_Det] = []
    s3: list[_Det] = []
    # S1 refined off the grid, computed on first use and shared by the two stages' leakage tests
    q1 = functools.cache(lambda: _refined_s1(ym, beams, elements, s1, params))
    if params.max_order >= 2 and s1:
        tcr2, d2 = _stage_double(ym, beams, elements, grid, fov_cols, params, s1, q1, used)
        s2 = _merge(d2, params.merge_radius_m, params.cap)
        maps["double-bounce"] = _combine(tcr2, shape, fov_cols)
    if params.max_order >= 3 and s1 and (s2 or params.triple_rx_anchors == "s1+s2"):
        tcr3, d3 = _stage_triple(ym, beams, elements, grid, params, s1, s2, q1, used)
        s3 = _merge(d3, params.merge_radius_m, params.cap)
        maps["triple-bounce"] = _combine(tcr3, shape, np.ones(shape[1], bool))
    for name in list(VARIANTS)[: params.max_order]:
        maps.setdefault(name, (np.full(shape, np.nan), np.full(shape, np.nan)))

    pose_xy = np.asarray(cell["pose_xy"].values, float).reshape(2)
    yaw = float(cell["pose_yaw_deg"]) + float(cell["orientation"]) if "orientation" in cell.coords else float(
        cell["pose_yaw_deg"])
    unit = "dB" if params.cfar_scale == "db" else "1"

    def to_det(d: _Det, variant: str, order: int) -> Detection:
        g = local_to_global(d.xy[None], pose_xy, yaw)[0]
        return Detection(variant, float(g[0]), float(g[1]), float(d.tcr), unit, order)

    dets = [to_det(d, "single-bounce", 1) for d in s1]
    dets += [to_det(d, "double-bounce", 2) for d in s2 if d.reported]
    dets += [to_det(d, "triple-bounce", 3) for d in s3]
    dets += [to_det(d, BASELINE, 1) for d in baseline]
    ds = _maps_dataset(maps, grid, unit, pose_xy, yaw, params)
    anchors = [used.get(b.configs, {}).get("anchors", {}) for b in beams]
    ds.attrs["anchors"] = json.dumps([{"tx_configs": list(b.configs), "double_bounce": a.get("double_bounce", []),
                                       "double_bounce_excluded_deg": a.get("double_bounce_excluded_deg"),
                                       "triple_bounce": a.get("triple_bounce", [])} for b, a in zip(beams, anchors)])
    if params.beam_maps:
        ds = ds.assign(_beam_maps(used, beams, list(VARIANTS)[: params.max_order], shape, fov_cols))
    extra = {"local": {"S1": [d.xy.tolist() for d in s1], "S2": [d.xy.tolist() for d in s2],
                       "S2_reported": [d.xy.tolist() for d in s2 if d.reported],
                       "S3": [d.xy.tolist() for d in s3]},
             "beams": [b.config if len(b.configs) == 1 else list(b.configs) for b in beams],
             "mainlobe_deg": [b.mainlobe_deg for b in beams]}
    return AlgorithmResult(dets, ds, extra)


def _beam_maps(used: dict, beams: list[_Beam], stages: list[str], shape, fov_cols) -> dict:
    """``power_<stage>_beam`` (beam, range, azimuth): each beam's own power map, NaN where its stage left a
    cell out or the beam had no anchors (``beam_maps=True``); the ``power_<stage>`` maps are their maximum."""
    out = {}
    for name in stages:
        cube = np.full((len(beams), *shape), np.nan, np.float32)
        cols = np.ones(shape[1], bool) if name == "triple-bounce" else fov_cols
        for k, b in enumerate(beams):
            if name in used.get(b.configs, {}):
                cube[k][:, cols] = used[b.configs][name]
        out[f"power_{name.replace('-', '_')}_beam"] = (("beam", "range", "azimuth"), cube, {
            "units": "1", "long_name": f"{name} matched-filter power of each beam (beam k: entry k of the anchors attr)"})
    return out


def _maps_dataset(maps, grid: PolarGrid, unit: str, pose_xy, yaw: float, params: HydraParams) -> xr.Dataset:
    data = {}
    what = {"single-bounce": "|sigma_p|^2 (eq. 4)", "double-bounce": "(mean over anchors p of |sigma_p;p'|)^2 (eq. 9)",
            "triple-bounce": "(mean over anchor pairs (p, p') of |sigma_p;p'';p'|)^2 (eq. 10)"}
    for name, (tcr, power) in maps.items():
        key = name.replace("-", "_")
        data[f"tcr_{key}"] = (("range", "azimuth"), tcr.astype(np.float32),
                              {"units": unit, "long_name": f"{name} OS-CFAR target-to-clutter ratio"})
        data[f"power_{key}"] = (("range", "azimuth"), power.astype(np.float32),
                                {"units": "1", "long_name": f"{name} matched-filter power {what.get(name, '|sigma|^2')}"})
    return xr.Dataset(
        data,
        coords={
            "range_m": ("range", grid.range_m, {"units": "m", "long_name": "range from the radar reference point"}),
            "azimuth_deg": ("azimuth", grid.azimuth_deg,
                            {"units": "degree", "long_name": "azimuth, radar-local, CCW from boresight"}),
        },
        attrs={"pose_x_m": float(pose_xy[0]), "pose_y_m": float(pose_xy[1]), "yaw_deg": float(yaw),
               "cfar_scale": params.cfar_scale, "method": params.method, "window": params.window,
               # so that a map read back from the store says which sum it holds
               "matched_filter": "(1/W) sum_n taps_n y_n conj(model_n(L)), SPEC section 1, taps = the fast-time "
                                 "window (all 1 for window=none: the plain SPEC sum)",
               "anchors_doc": "anchors (JSON), per beam (its tx_configs, summed coherently when several): the S1 "
                              "points p of eq. 9 (double_bounce) and the pairs (p, p') of eq. 10 (triple_bounce) "
                              "that the beam's map averages over, radar-local metres (SPEC section 1), and the "
                              "azimuth interval its double-bounce map leaves out (double_bounce_excluded_deg, "
                              "null when none); each power map is the maximum over the beams"},
    )


# ----------------------------------------------------------------------------- metrics (SPEC section 4)


def hydra_metrics(result: AlgorithmResult, truth_objects: list[dict], *, radius_m: float = 0.3,
                  beyond_fov: bool | None = None) -> list[dict]:
    """Per-variant metric rows: ``localization_error`` per target, ``detections``, precision/recall.

    For Hydra variant X the detection set is every Hydra detection of order
    <= X's order (SPEC section 4); ``baseline`` uses its own detections.
    Targets are the truth objects with ``role == target`` (optionally only the
    ``beyond_fov`` ones).  Precision leaves out detections of the objects SPEC
    marks "not scored" (reflectors, clutter such as walls; see
    :func:`radarflow.ops.metrics.precision_recall`): finding the reflector
    Hydra bounces off is not a false alarm.  Rows are dicts with ``variant, metric, value,
    unit, target_id`` (``target_id`` None for the set-level metrics).

    Examples
    --------
    >>> res = AlgorithmResult([Detection("single-bounce", 0.0, 1.0, 5.0, "1", 1)], xr.Dataset())
    >>> rows = hydra_metrics(res, [{"id": "h", "kind": "human", "x": 0.0, "y": 1.2}])
    >>> [(r["metric"], round(r["value"], 3)) for r in rows if r["variant"] == "single-bounce"][:2]
    [('localization_error', 0.2), ('detections', 1.0)]
    """
    tg = _metrics.targets(truth_objects, beyond_fov=beyond_fov)
    outlines = [_metrics.outline_points(o) for o in tg]
    scored_ids = {id(o) for o in tg}
    unscored = [_metrics.outline_points(o) for o in truth_objects if id(o) not in scored_ids]
    rows: list[dict] = []
    sets = {v: [d for d in result.detections if d.variant in VARIANTS and (d.order or 0) <= k]
            for v, k in VARIANTS.items()}
    sets[BASELINE] = result.by_variant(BASELINE)
    for variant, dets in sets.items():
        xy = np.array([[d.x_m, d.y_m] for d in dets], float).reshape(-1, 2)
        for obj, pts in zip(tg, outlines):
            rows.append(dict(variant=variant, metric="localization_error",
                             value=_metrics.localization_error(pts, xy), unit="m", target_id=str(obj.get("id"))))
        rows.append(dict(variant=variant, metric="detections", value=float(len(xy)), unit="1", target_id=None))
        prec, rec = _metrics.precision_recall(outlines, xy, radius_m=radius_m, unscored_sets=unscored)
        tag = f"{radius_m:g}".replace(".", "p")
        rows.append(dict(variant=variant, metric=f"precision_{tag}", value=prec, unit="1", target_id=None))
        rows.append(dict(variant=variant, metric=f"recall_{tag}", value=rec, unit="1", target_id=None))
    return rows


__all__ = ["HydraParams", "hydra_localize", "hydra_metrics", "beam_pattern", "mainlobe"]
