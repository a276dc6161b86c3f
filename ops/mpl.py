"""Multi-person localization (MPL) with translation + rotation SAR (TTW paper section III).

Pipeline, per trial (``ds.sel(trial=t)`` of the SPEC UWB dataset):

1. eq. 2-3: breathing-variance profile ``sigma_{p,s}`` of every captured
   (radar, pose, orientation) cell (:mod:`radarflow.ops.breathing`);
2. eq. 4: peak sets with window ``w`` (:func:`peak_set`), eq. 5: their union
   over the orientations of each position (:func:`range_union`);
3. eq. 6: Gaussian ring intensity maps ``I_p`` on a global grid
   (:func:`ring_maps`), eq. 7: the sum over every subset of positions of size
   ``>= n_p`` of the product of the maps (:func:`combine_subsets`);
4. the 99th-percentile threshold ``tau_I`` and person estimates from the map
   above it (:func:`extract_people`: local maxima, or connected regions, refined
   to intensity-weighted centroids);
5. the paper's baseline (Fig. 1e): the superposition of the ``sigma`` profiles
   themselves over the grid (:func:`sigma_superposition_map`), thresholded and
   extracted the same way.

Interpretations (the paper does not say)
----------------------------------------
* ``w`` (peak window, bins): default 2 (+-10 cm).  The breathing signature of
  one person covers 2-3 adjacent bins (pulse ``sigma_r`` = 4.8 cm ~ one 5.1 cm bin,
  plus body sway); ``w = 2`` keeps one peak per person while two people 15 cm or
  more apart in range still give two peaks.
* How ``w``, ``n_p`` and ``peak_rel_max`` were checked (not tuned to the
  reproduction's ratios): on seeds 100-119 of the eight TTW settings
  (disjoint from the seeds 0-19 that ``benchmarks/repro_mpl.py`` reports), with
  the objective "mean over the four configurations of the 90th-percentile
  Chamfer distance", over ``w`` in {1, 2, 3}, ``peak_rel_max`` in {0.1, 0.15, 0.2}
  and ``n_p`` (5 positions) in {4, 5}: ``w = 1`` and ``w = 2`` tie (0.187 vs 0.195 m,
  4 %, well inside the seed-to-seed spread of a p90 over 40 trials), ``w = 3``
  is 13 % worse; ``peak_rel_max`` 0.1 and 0.2 are 15-20 % worse than 0.15; ``n_p``
  = 5 of 5 is 10 % worse than 4 of 5.  The physically motivated defaults were kept.
* Eq. 4 as written keeps every local maximum, including those of the noise floor;
  with a union over 12 orientations that fills the map with rings.  A peak is
  therefore kept only when ``sigma(d) >= peak_min_ratio * median_d sigma(d)``
  (default 2.0, i.e. 6 dB above the profile's median, which is the noise floor
  because people occupy a few of ~190 bins), and
  ``sigma(d) >= peak_rel_max * max sigma`` (default 0.15, i.e. within 16.5 dB
  of the strongest sigma of the same radar position over all its orientations):
  the breathing-modulated multipath of a person off the room's walls comes back
  15-20 dB below the direct echo, and on simulated scenes with first-order wall
  multipath this gate cut the false estimates from ~4 to ~1 per trial.  The
  reference is the position's strongest orientation, not each profile's own
  maximum, because an orientation that looks at a side wall sees the multipath
  more strongly than the people.  ``peak_min_ratio = peak_rel_max = 0`` is
  the literal eq. 4.
* ``n_p`` (minimum subset size): default ``max(2, ceil(0.75 P))`` for ``P``
  positions (3 of 3, 4 of 5).  Products of pairs alone leave a ghost at every
  crossing of two rings: on simulated 3-position scenes ``n_p = 2`` gave about
  seven false estimates per trial and a 90th-percentile Chamfer twice that of
  ``n_p = 3``; with 5 positions ``n_p = 4`` halved the false estimates of
  ``n_p = 3`` while still tolerating one position that misses a person (out of its
  beam, or two people merged into one peak).  The sum over subsets of products is the sum of elementary
  symmetric polynomials ``e_k(I_1..I_P)``, ``k >= n_p``, computed exactly by the
  recurrence ``e_k <- e_k + I_p e_{k-1}``; ``method="exact"`` enumerates the subsets.
* The grid: by default the room in front of the aperture, in the boresight
  direction of orientation 0 (mean pose yaw): the aperture +-``grid_margin_m``
  (2.5 m) laterally and ``grid_depth_m`` (6 m) forwards, at ``resolution_m``
  (2 cm).  Isotropic rings cannot tell front from back of a straight aperture
  (the map is mirror-symmetric about it), so the grid must not extend behind it;
  the 99th-percentile threshold also depends on the grid area, so a room-sized
  grid is what the paper's percentile refers to.
* Ranges are bin centres ``range_offset_m + d * bin_length_m`` of each cell.
* Known-wall compensation (extension, off by default: the paper does not
  describe one): a wall between radar and people delays every echo by its
  electrical excess ``~(sqrt(eps_r) - 1) d`` (18 cm for 25 cm at eps_r 3), so the
  rings of eq. 6 come out too large and every estimate moves away from the
  aperture by about that much: on the simulated 20-seed reproduction this bias
  alone put a floor of ~0.2 m under every through-wall Chamfer distance and
  made the wall p90 1.7x the line-of-sight one.  With ``wall_distance_m`` set
  (front face ``u . x = wall_distance_m``, ``u`` along ``wall_normal_deg`` or the
  mean pose yaw; ``wall_thickness_m``, assumed ``wall_eps_r``), eq. 6 uses the
  one-way electrical range of the refracted ray to pixels behind the wall
  (:func:`wall_range`, first order, < 0.5 cm from the exact Snell ray) instead
  of ``|x - p|``: the standard through-the-wall-imaging correction, which needs
  the wall's position, thickness and permittivity (measured or assumed; a wrong
  eps_r leaves a residual bias of ``(sqrt(eps_true) - sqrt(eps_assumed)) d``).
* Peaks nearer than ``min_range_m`` (0.4 m; TX-RX leakage region) are dropped.
* An optional empty-scene ``background`` (same radar/pose/orientation) removes
  a clutter-motion floor: ``sigma <- sqrt(max(sigma^2 - sigma_bg^2, 0))``.
  (Its slow-time mean could not change eq. 3, which removes every bin's mean.)
* Eq. 5 is the literal set union of the orientations' peak ranges (bins).  Peaks
  of one echo in adjacent bins from different orientations stay two rings 5 cm
  apart (a broadened ring); merging such near-duplicates (within 1 or 2 bins)
  changed no 90th-percentile Chamfer distance of the 20-seed reproduction by
  more than 2 %, so the union is left as the paper writes it.  What rotation adds
  in the simulated scenes: at orientation 0 two people within ``w`` bins of range
  from a position give one peak, and weak off-axis people fall under the
  ``peak_rel_max`` gate; the other orientations reweight the echoes by the beam
  and recover them (true ranges without a ring within 6 cm: 24 of 237 at 3
  positions without rotation, 2 of 237 with it, seeds 0-19).  A merged ring still
  passes within a few cm of both people, so these recoveries change the product
  map little; without the person selection below the Chamfer distance is
  dominated by ghost estimates where rings of different people from every
  position happen to cross (~1 false estimate per trial in every configuration).
* Person selection among the estimates above ``tau_I`` (an extension of eq. 7's
  "pixels above tau_I", which the issue allows as a documented extraction):
  eq. 7 peaks not only at the people but wherever one ring of each position
  crosses, and with 3 collinear positions and 3-5 people such crossings of
  rings of *different* people rise above the 99th percentile even with exact
  rings (two of them in ``test_explain_cover_drops_ghosts_and_keeps_a_person_whose_ring_is_shared``).
  Default ``explain="cover"`` (:func:`explain_cover`): keep the *smallest* set
  of estimates whose rings (a ring passes through an estimate when the ranges
  differ by at most ``explain_capture_sigma`` (2) ``sigma_I``) include every ring
  that any estimate explains, and among those the one of largest summed
  intensity.  A ghost is made of rings the people already explain, so it adds
  nothing to the cover; a person sharing a ring with a neighbour still
  explains their other rings and stays.  ``explain="greedy"``
  (:func:`explain_away`, the previous default, ``explain_gain`` 0.5): accept
  estimates strongest first and scale the rings each accepted one lies on by
  ``1 - gain``, keeping a candidate while its remaining intensity reaches
  ``tau_I`` (CLEAN's sequential subtraction, Hogbom 1974, applied to rings).
  Its weakness, seen on simulated scenes with five people within 2 x 1 m: a
  ghost stronger than the people is accepted first, halves their rings, and
  two true people then fall under ``tau_I``.  ``explain="none"`` keeps every
  estimate (the literal eq. 7 reading).  How the rule was chosen: on the
  held-out seeds 100-119 of the eight TTW settings (never the reported seeds
  0-39), 90th-percentile Chamfer (3 positions / 3 + rotation / 5 / 5 + rotation,
  LOS and wall pooled): none 0.252 / 0.219 / 0.184 / 0.127 m, greedy 0.241 /
  0.125 / 0.184 / 0.074 m, cover 0.273 / 0.085 / 0.172 / 0.055 m (mean over the
  four 0.146 against 0.156 m; mean person-count error 0.33 / 0.05 / 0.42 / 0.12
  against 0.62 / 0.28 / 0.47 / 0.12); capture radii 1-3 sigma_I changed the
  cover's mean p90 by < 5 %, so the existing 2 sigma_I was kept.  Cost: the
  ``2^n`` subsets of ``n`` candidates, searched exhaustively up to ``n = 12``
  (0.6 ms for 8 candidates, 6 ms for 12; the simulated trials had at most 10),
  the weaker ones beyond that by a greedy completion.
* Relative intensity gate (extension, ``min_score_rel``, default 0.02; 0 is
  off): the ``mpl`` estimates below this fraction of the strongest one (17 dB
  down) are dropped before the person selection, as ``peak_rel_max`` does for
  the range-profile peaks.  With 5 positions eq. 7 sums 6 products at a person
  every position sees but a single one where only 4 rings cross, so the map's
  intensities span a wide range, and the cover kept faint estimates (1-5 % of
  the strongest) that each explain one multipath ring: on the held-out seeds
  100-119 the 5-position person count was 0.23 too high on average.  Chosen on
  the saved candidates of the held-out seeds, with the cover, p90 Chamfer (3
  positions / 3 + rotation / 5 / 5 + rotation): off 0.273 / 0.085 / 0.172 /
  0.055 m, 0.01 0.253 / 0.085 / 0.134 / 0.040 m, 0.02 0.253 / 0.085 / 0.123 /
  0.038 m, 0.05 0.253 / 0.085 / 0.228 / 0.038 m; the 5-position count bias went
  from +0.23 to -0.07.  On the report seeds 0-39 (``benchmarks/repro_mpl.py``)
  0.02 gives 0.222 / 0.137 / 0.124 / 0.074 m against 0.195 / 0.137 / 0.160 /
  0.086 m without it: 5 positions better, 3 positions worse (it drops a faint
  true person there now and then), the mean of the four 0.139 against 0.145 m;
  wall / LOS 1.26x against 1.06x.  It applies whatever ``explain`` is.
* Person estimates: eq. 7 defines the estimate as the *set of pixels* above
  ``tau_I``; a detection table needs points.  Default ``extraction="peaks"``:
  every local maximum of ``S`` above ``tau_I`` (at least ``min_separation_m`` =
  0.3 m apart, about half the spacing of seated people) refined to the
  intensity-weighted centroid of its neighbourhood.  ``extraction="regions"``
  gives one weighted centroid per 8-connected region of ``S >= tau_I``; on
  simulated scenes it merged two neighbours into one region (and one estimate
  between them) often enough to raise the 90th-percentile Chamfer by 10-40 %.
  The score is the peak ``S``.
* Band-pass: off by default (``bandpass=False``), because the paper's eqs. 2-3
  use the raw frames; with it on, a zero-phase Butterworth band-pass
  (0.1-0.8 Hz, :func:`radarflow.ops.breathing.breathing_bandpass`) runs on the
  frame-counter grid before eq. 3, which rejects ~11 dB of white noise and any
  motion faster than breathing (fans, vibration) for low-SNR or cluttered
  captures.  On the simulated scenes at the default SNR it changed the
  90th-percentile Chamfer by < 10 %.
* Beam-weighted variant (``beam_weighted=True``, variant ``mpl-beam``): no union
  over orientations; every orientation's rings are weighted by the X4's
  two-way antenna pattern towards the pixel, then summed per position.  An
  extension, not the paper's method.
"""

from __future__ import annotations

import itertools
from typing import Literal

import numba
import numpy as np
import pydantic
import xarray as xr
from scipy import ndimage

from radarflow.ops.breathing import sigma_profile
from radarflow.ops.detections import AlgorithmResult, Detection

Method = Literal["fast", "exact"]
Extraction = Literal["regions", "peaks"]
Explain = Literal["cover", "greedy", "none"]
SQRT_2PI = float(np.sqrt(2 * np.pi))


class MplParams(pydantic.BaseModel, extra="forbid"):
    """Every parameter of :func:`mpl_localize` with its default (see the module docstring)."""

    sigma_i_m: float = pydantic.Field(0.05, gt=0, description="ring width sigma_I (eq. 6), m")
    window_bins: int = pydantic.Field(2, ge=1, description="peak window w (eq. 4), bins")
    min_subset: int | None = pydantic.Field(
        None, ge=1, description="minimum subset size n_p (eq. 7); None: max(2, ceil(0.75 * positions)), capped at positions")
    percentile: float = pydantic.Field(99.0, gt=0, lt=100, description="threshold tau_I percentile (eq. 7)")
    peak_min_ratio: float = pydantic.Field(2.0, ge=0, description="peak gate: sigma >= ratio * median sigma")
    peak_rel_max: float = pydantic.Field(0.15, ge=0, le=1, description="peak gate: sigma >= fraction * max sigma of the profile")
    min_range_m: float = pydantic.Field(0.4, ge=0, description="drop peaks nearer than this, m")
    max_range_m: float | None = pydantic.Field(None, gt=0, description="drop peaks farther than this, m")
    bandpass: bool = pydantic.Field(False, description="breathing band-pass before eq. 3")
    band_hz: tuple[float, float] = (0.1, 0.8)
    bandpass_order: int = pydantic.Field(2, ge=1)
    extent_m: tuple[float, float, float, float] | None = pydantic.Field(
        None, description="grid (x_min, x_max, y_min, y_max), global frame, m; None: the room in front")
    grid_margin_m: float = pydantic.Field(2.5, gt=0)
    grid_depth_m: float = pydantic.Field(6.0, gt=0)
    resolution_m: float = pydantic.Field(0.02, gt=0)
    n_sigma: float = pydantic.Field(5.0, gt=0, description="fast rings are evaluated within n_sigma * sigma_I")
    method: Method = "fast"
    beam_weighted: bool = pydantic.Field(False, description="also compute the beam-weighted variant 'mpl-beam'")
    beamwidth_deg: float = pydantic.Field(65.0, gt=0, lt=360)
    back_lobe_db: float = -20.0
    min_region_px: int = pydantic.Field(1, ge=1, description="smallest connected region kept, pixels")
    extraction: Extraction = pydantic.Field("peaks", description="'regions' or 'peaks' (see extract_people)")
    min_separation_m: float = pydantic.Field(0.3, gt=0, description="'peaks': least distance between two estimates, m")
    explain: Explain = pydantic.Field(
        "cover", description="person selection among the 'mpl' estimates above tau_I: 'cover' (the fewest estimates "
                             "that explain every ring any estimate explains), 'greedy' (sequential explain-away with "
                             "explain_gain) or 'none' (every estimate)")
    explain_gain: float = pydantic.Field(
        0.5, ge=0, le=1, description="explain='greedy': each accepted estimate scales the rings it lies on by "
                                     "(1 - gain); 0: every estimate above tau_I is kept")
    explain_capture_sigma: float = pydantic.Field(
        2.0, gt=0, description="a ring 'passes through' an estimate when their ranges differ by at most this many sigma_I")
    min_score_rel: float = pydantic.Field(
        0.02, ge=0, lt=1, description="'mpl' estimates below this fraction of the strongest one's intensity are dropped "
                                      "before the person selection (extension; 0: off; see the module notes)")
    wall_distance_m: float | None = pydantic.Field(
        None, description="known wall (extension): its front face is the plane u . x = this (global frame, m), u the "
                          "unit vector of wall_normal_deg; None: no wall compensation (the paper)")
    wall_thickness_m: float = pydantic.Field(0.25, gt=0, description="known wall thickness, m (the paper's 25 cm brick)")
    wall_eps_r: float = pydantic.Field(3.0, ge=1, description="assumed relative permittivity of the known wall")
    wall_normal_deg: float | None = pydantic.Field(
        None, description="direction of the wall normal u (deg CCW from +x, pointing away from the radar); None: mean pose yaw")


def default_min_subset(n_positions: int) -> int:
    """Default ``n_p``: ``max(2, ceil(0.75 P))`` capped at ``P`` (3 -> 3, 4 -> 3, 5 -> 4).

    Examples
    --------
    >>> [default_min_subset(p) for p in (1, 2, 3, 4, 5, 8)]
    [1, 2, 3, 3, 4, 6]
    """
    return min(n_positions, max(2, int(np.ceil(0.75 * n_positions))))


# ----------------------------------------------------------------------------- peaks


def peak_set(sigma: np.ndarray, *, window: int, min_ratio: float = 0.0, rel_max: float = 0.0,
             reference: float | None = None) -> np.ndarray:
    """Bins ``d`` with ``sigma(d) >= sigma(l)`` for ``l = d - w .. d + w`` (eq. 4).

    Parameters
    ----------
    sigma : ndarray (range_bin,)
        Breathing-variance profile (NaN bins are never peaks).
    window : int
        ``w`` in bins; the window is clipped at the profile's ends.
    min_ratio : float
        Also require ``sigma(d) >= min_ratio * nanmedian(sigma)`` (0: literal eq. 4).
    rel_max : float
        Also require ``sigma(d) >= rel_max * reference`` (0: off).
    reference : float, optional
        The level ``rel_max`` refers to; default ``nanmax(sigma)``.

    Returns
    -------
    ndarray of int: the peak bins, ascending.

    Notes
    -----
    TTW paper eq. 4.  A plateau of equal values gives every bin of it; bins with
    ``sigma = 0`` (no slow-time variation at all) are never peaks.

    Examples
    --------
    >>> peak_set(np.array([0.0, 3, 1, 1, 5, 2, 0]), window=1).tolist()
    [1, 4]
    >>> peak_set(np.array([0.0, 3, 1, 1, 5, 2, 0]), window=3).tolist()
    [4]
    """
    s = np.asarray(sigma, float)
    if s.ndim != 1:
        raise ValueError(f"sigma has shape {s.shape!r}; expected one profile (range_bin,)")
    if window < 1:
        raise ValueError(f"window={window!r} must be >= 1 bin")
    filled = np.where(np.isfinite(s), s, -np.inf)
    local_max = ndimage.maximum_filter1d(filled, size=2 * window + 1, mode="constant", cval=-np.inf)
    keep = np.isfinite(s) & (filled >= local_max) & (filled > 0)
    if min_ratio > 0:
        keep &= filled >= min_ratio * np.nanmedian(s)
    if rel_max > 0 and keep.any():
        keep &= filled >= rel_max * (np.nanmax(s) if reference is None else reference)
    return np.flatnonzero(keep)


def range_union(peak_ranges: list[np.ndarray]) -> np.ndarray:
    """``Range(p)``: the union over orientations of the peak ranges (eq. 5), sorted, metres.

    Examples
    --------
    >>> range_union([np.array([1.0, 2.0]), np.array([2.0, 3.5])]).tolist()
    [1.0, 2.0, 3.5]
    """
    if not peak_ranges:
        return np.zeros(0)
    return np.unique(np.concatenate([np.asarray(r, float).ravel() for r in peak_ranges]))


# ----------------------------------------------------------------------------- ring maps


NO_WALL = (0.0, 1.0, 0.0, 0.0, 1.0)
"""``wall`` argument of the kernels without a wall: (u_x, u_y, front-face offset, thickness 0, index)."""


@numba.njit(cache=True)
def _wall_range(dx, dy, px, py, wall):
    """Range ``|x - p|`` of a pixel offset ``(dx, dy)`` from a radar at ``(px, py)``, or, behind a
    known wall, its one-way electrical range (see :func:`wall_range`)."""
    rho = np.sqrt(dx * dx + dy * dy)
    ux, uy, off, d, n = wall
    if d <= 0.0 or rho == 0.0:
        return rho
    h1 = off - (px * ux + py * uy)
    along = dx * ux + dy * uy
    if h1 <= 0.0 or along <= h1 + d:
        return rho
    c = along / rho
    return rho + d * (np.sqrt(n * n - (1.0 - c * c)) - c)


def wall_range(dx: np.ndarray, dy: np.ndarray, radar_xy: np.ndarray, wall: tuple) -> np.ndarray:
    """One-way electrical range from a radar at ``radar_xy`` to pixels offset ``(dx, dy)`` from it (numpy).

    ``wall = (u_x, u_y, offset, thickness, n)``: a slab whose front face is the
    plane ``u . x = offset`` (``u`` the unit normal pointing away from the radar,
    global frame), of ``thickness`` (m) and refractive index ``n = sqrt(eps_r)``.
    Pixels beyond the back face get ``rho + d (sqrt(n^2 - sin^2 theta) - cos theta)``
    (``theta`` the angle of the straight line to the normal): the electrical length
    of the refracted ray, to first order in the slab's lateral ray displacement
    (within 0.5 cm of the exact Snell ray for a 25 cm slab, eps_r 3-4.5, at the
    TTW scene's ranges and angles; the test compares it with
    :func:`radarflow.ops.uwb_sim.slab_path`).  Other pixels: ``rho``.

    Examples
    --------
    >>> w = (0.0, 1.0, 1.0, 0.25, 3.0 ** 0.5)
    >>> round(float(wall_range(np.array(0.0), np.array(3.0), np.zeros(2), w)), 4)   # 3 + (sqrt(3) - 1) 0.25
    3.183
    """
    dx = np.asarray(dx, float)
    dy = np.asarray(dy, float)
    rho = np.sqrt(dx**2 + dy**2)
    ux, uy, off, d, n = (float(v) for v in wall)
    if d <= 0:
        return rho
    h1 = off - (float(radar_xy[0]) * ux + float(radar_xy[1]) * uy)
    along = dx * ux + dy * uy
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.where(rho > 0, along / np.where(rho > 0, rho, 1.0), 1.0)
        extra = d * (np.sqrt(n * n - (1.0 - c * c)) - c)
    return np.where((h1 > 0) & (along > h1 + d), rho + extra, rho)


@numba.njit(parallel=True, cache=True)
def _ring_kernel(x, y, cx, cy, radii, ptr, yaw, weighted, half_bw, floor, sigma, n_sigma, n_p, wall, out, per):
    ny, nx = out.shape
    n_pos = cx.shape[0]
    inv2 = 0.5 / (sigma * sigma)
    norm = 1.0 / (SQRT_2PI * sigma)
    cut = n_sigma * sigma
    keep_per = per.shape[0] == n_pos
    ln2 = np.log(2.0)
    for iy in numba.prange(ny):
        vals = np.empty(n_pos)
        e = np.empty(n_pos + 1)
        for ix in range(nx):
            zeros = 0
            for p in range(n_pos):
                if zeros > n_pos - n_p and not keep_per:
                    vals[p] = 0.0
                    continue
                dx = x[ix] - cx[p]
                dy = y[iy] - cy[p]
                rho = _wall_range(dx, dy, cx[p], cy[p], wall)
                a, b = ptr[p], ptr[p + 1]
                j = a + np.searchsorted(radii[a:b], rho - cut)
                acc = 0.0
                az = 0.0
                if weighted:
                    az = np.arctan2(dy, dx)
                while j < b:
                    dr = rho - radii[j]
                    if dr < -cut:
                        break
                    g = np.exp(-dr * dr * inv2)
                    if weighted:
                        t = az - yaw[j]
                        t = (t + np.pi) % (2 * np.pi) - np.pi
                        w = np.exp(-ln2 * (t / half_bw) ** 2)
                        g *= max(w, floor)
                    acc += g
                    j += 1
                vals[p] = acc * norm
                if acc == 0.0:
                    zeros += 1
                if keep_per:
                    per[p, iy, ix] = vals[p]
            e[0] = 1.0
            for k in range(1, n_pos + 1):
                e[k] = 0.0
            for p in range(n_pos):
                for k in range(p + 1, 0, -1):
                    e[k] += e[k - 1] * vals[p]
            s = 0.0
            if zeros <= n_pos - n_p:
                for k in range(n_p, n_pos + 1):
                    s += e[k]
            out[iy, ix] = s


@numba.njit(parallel=True, cache=True)
def _lookup_kernel(x, y, cx, cy, r0, dr, tables, n_p, symmetric, wall, out):
    """Per pixel: ``v_g = table_g(|x - c_g|)`` (linear interpolation), then
    ``sum_{k >= n_p} e_k(v)`` (``symmetric``) or ``sum_g v_g``."""
    ny, nx = out.shape
    n_g, n_t = tables.shape
    for iy in numba.prange(ny):
        vals = np.empty(n_g)
        e = np.empty(n_g + 1)
        for ix in range(nx):
            nz = 0
            for g in range(n_g):
                vals[g] = 0.0
            for g in range(n_g):
                if symmetric and g - nz > n_g - n_p:
                    break  # too many zero factors: every product of >= n_p maps vanishes
                dx = x[ix] - cx[g]
                dy = y[iy] - cy[g]
                u = (_wall_range(dx, dy, cx[g], cy[g], wall) - r0[g]) / dr[g]
                v = 0.0
                if u >= 0.0 and u < n_t - 1:
                    k = int(u)
                    f = u - k
                    v = (1.0 - f) * tables[g, k] + f * tables[g, k + 1]
                vals[g] = v
                if v != 0.0:
                    nz += 1
            s = 0.0
            if not symmetric:
                for g in range(n_g):
                    s += vals[g]
            elif nz >= n_p:
                e[0] = 1.0
                for k in range(1, n_g + 1):
                    e[k] = 0.0
                for g in range(n_g):
                    for k in range(g + 1, 0, -1):
                        e[k] += e[k - 1] * vals[g]
                for k in range(n_p, n_g + 1):
                    s += e[k]
            out[iy, ix] = s


def radial_tables(rings: list[np.ndarray], *, sigma: float, n_sigma: float = 5.0,
                  step: float | None = None) -> tuple[np.ndarray, float]:
    """Eq. 6 as a function of range, ``f_p(rho) = sum_r N(rho - r; sigma)``, tabulated per position.

    Each ring fills only the table entries within ``n_sigma * sigma`` of its
    radius (rings restricted to a few sigma).  Returns ``(tables (P, n), step)``
    with entry ``i`` at ``rho = i * step``; ``step`` defaults to ``sigma / 64``
    (linear-interpolation error ``< (1/64)^2 / 8 = 3e-5`` of a ring's peak).
    """
    step = sigma / 64 if step is None else step
    r_max = max([float(np.max(r)) for r in rings if len(r)] + [0.0]) + (n_sigma + 1) * sigma
    n = int(np.ceil(r_max / step)) + 2
    tables = np.zeros((len(rings), n))
    half = int(np.ceil(n_sigma * sigma / step))
    norm = 1.0 / (SQRT_2PI * sigma)
    for p, radii in enumerate(rings):
        for r in np.asarray(radii, float).ravel():
            i0 = int(round(r / step))
            idx = np.arange(max(i0 - half, 0), min(i0 + half + 1, n))
            tables[p, idx] += norm * np.exp(-((idx * step - r) ** 2) / (2 * sigma**2))
    return tables, step


def _pack_rings(rings: list[np.ndarray], yaws: list[np.ndarray] | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ptr = np.zeros(len(rings) + 1, np.int64)
    radii, yaw = [], []
    for i, r in enumerate(rings):
        r = np.asarray(r, float).ravel()
        order = np.argsort(r, kind="stable")
        radii.append(r[order])
        yaw.append(np.zeros(len(r)) if yaws is None else np.asarray(yaws[i], float).ravel()[order])
        ptr[i + 1] = ptr[i] + len(r)
    return (np.concatenate(radii) if radii else np.zeros(0)), ptr, (np.concatenate(yaw) if yaw else np.zeros(0))


def _check_maps_args(centres: np.ndarray, rings: list[np.ndarray], min_subset: int) -> np.ndarray:
    c = np.asarray(centres, float)
    if c.ndim != 2 or c.shape[1] != 2:
        raise ValueError(f"centres has shape {c.shape!r}; expected (n_positions, 2)")
    if len(rings) != len(c):
        raise ValueError(f"got {len(rings)} ring sets for {len(c)} positions; expected one per position")
    if not 1 <= min_subset <= len(c):
        raise ValueError(f"min_subset (n_p) = {min_subset!r}; valid: 1..{len(c)} for {len(c)} positions")
    return c


def ring_maps(
    x: np.ndarray,
    y: np.ndarray,
    centres: np.ndarray,
    rings: list[np.ndarray],
    *,
    sigma: float = 0.05,
    min_subset: int = 2,
    method: Method = "fast",
    n_sigma: float = 5.0,
    ring_yaw_rad: list[np.ndarray] | None = None,
    beamwidth_deg: float = 65.0,
    back_lobe_db: float = -20.0,
    per_position: bool = False,
    wall: tuple | None = None,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Eq. 6 ring maps ``I_p`` and their eq. 7 subset combination ``S`` on the grid ``(y, x)``.

    Parameters
    ----------
    x, y : ndarray (nx,), (ny,)
        Grid coordinates, global frame, m.
    centres : ndarray (n_positions, 2)
        Radar positions ``p``, global frame, m.
    rings : list of ndarray
        ``Range(p)`` per position (m).
    sigma : float
        ``sigma_I``, m.
    min_subset : int
        ``n_p``: ``S = sum_{|P_i| >= n_p} prod_{p in P_i} I_p``.
    method : {"fast", "exact"}
        ``fast``: numba; isotropic rings are summed into one radial table per
        position (:func:`radial_tables`, each ring restricted to ``n_sigma * sigma``,
        relative truncation error ``exp(-n_sigma^2 / 2)``) that every pixel
        interpolates; beam-weighted rings (or ``per_position``) are visited per
        pixel, again only those within ``n_sigma * sigma`` of its range.  Subsets
        by elementary symmetric polynomials.  ``exact``: numpy, eq. 6 evaluated over the
        whole grid for every ring, eq. 7 by enumerating every subset.
    ring_yaw_rad : list of ndarray, optional
        Per ring, the boresight (global, rad) whose two-way antenna pattern weights
        the ring (the beam-weighted variant); None: isotropic rings (the paper).
    per_position : bool
        Also return the ``I_p`` maps ``(n_positions, ny, nx)``.
    wall : tuple, optional
        A known wall ``(u_x, u_y, offset, thickness, n)`` (:func:`wall_range`): behind
        it ``|x - p|`` in eq. 6 is replaced by the one-way electrical range.

    Returns
    -------
    S : ndarray (ny, nx) float64
    I : ndarray (n_positions, ny, nx) or None

    Notes
    -----
    ``I_p(x) = sum_{r in Range(p)} exp(-(|x - p| - r)^2 / (2 sigma_I^2)) / sqrt(2 pi sigma_I^2)``
    (eq. 6) and eq. 7's cumulative map.

    Examples
    --------
    >>> g = np.linspace(-1, 1, 5)
    >>> s, _ = ring_maps(g, g, np.array([[0.0, 0.0], [1.0, 0.0]]), [np.array([1.0]), np.array([1.0])], min_subset=2)
    >>> s.shape
    (5, 5)
    """
    c = _check_maps_args(centres, rings, min_subset)
    if method not in ("fast", "exact"):
        raise ValueError(f"method={method!r}; valid: 'fast', 'exact'")
    half_bw = np.deg2rad(beamwidth_deg) / 2
    floor = 10 ** (back_lobe_db / 10)
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    wall_t = NO_WALL if wall is None else tuple(float(v) for v in wall)
    if method == "fast" and ring_yaw_rad is None and not per_position:
        tables, step = radial_tables(rings, sigma=sigma, n_sigma=n_sigma)
        out = np.empty((len(y), len(x)))
        zero = np.zeros(len(c))
        _lookup_kernel(x, y, c[:, 0].copy(), c[:, 1].copy(), zero, zero + step, tables, int(min_subset), True, wall_t, out)
        return out, None
    if method == "fast":
        radii, ptr, yaw = _pack_rings(rings, ring_yaw_rad)
        out = np.empty((len(y), len(x)))
        per = np.empty((len(c), len(y), len(x)) if per_position else (0, 1, 1))
        _ring_kernel(x, y, c[:, 0].copy(), c[:, 1].copy(), radii, ptr, yaw, ring_yaw_rad is not None,
                     half_bw, floor, float(sigma), float(n_sigma), int(min_subset), wall_t, out, per)
        return out, (per if per_position else None)
    maps = np.stack([
        ring_map_exact(x, y, c[p], rings[p], sigma=sigma,
                       yaw_rad=None if ring_yaw_rad is None else ring_yaw_rad[p], half_bw=half_bw, floor=floor,
                       wall=wall)
        for p in range(len(c))
    ])
    return combine_subsets(maps, min_subset=min_subset), (maps if per_position else None)


def ring_map_exact(x: np.ndarray, y: np.ndarray, centre: np.ndarray, radii: np.ndarray, *, sigma: float,
                   yaw_rad: np.ndarray | None = None, half_bw: float = np.deg2rad(32.5), floor: float = 0.01,
                   wall: tuple | None = None) -> np.ndarray:
    """Eq. 6 for one position evaluated directly over the whole grid for every ring (numpy reference)."""
    dx, dy = np.meshgrid(np.asarray(x, float) - centre[0], np.asarray(y, float) - centre[1])
    rho = np.sqrt(dx**2 + dy**2) if wall is None else wall_range(dx, dy, centre, wall)
    az = np.arctan2(dy, dx) if yaw_rad is not None else None
    out = np.zeros_like(rho)
    for j, r in enumerate(np.asarray(radii, float).ravel()):
        g = np.exp(-((rho - r) ** 2) / (2 * sigma**2))
        if yaw_rad is not None:
            t = np.angle(np.exp(1j * (az - yaw_rad[j])))
            g = g * np.maximum(np.exp(-np.log(2) * (t / half_bw) ** 2), floor)
        out += g
    return out / (SQRT_2PI * sigma)


def combine_subsets(maps: np.ndarray, *, min_subset: int) -> np.ndarray:
    """``sum_{P_i subset P, |P_i| >= n_p} prod_{p in P_i} I_p`` by enumerating every subset (eq. 7).

    Examples
    --------
    >>> combine_subsets(np.array([[2.0], [3.0], [5.0]]), min_subset=2).tolist()   # 6 + 10 + 15 + 30
    [61.0]
    """
    maps = np.asarray(maps, float)
    n = maps.shape[0]
    if not 1 <= min_subset <= n:
        raise ValueError(f"min_subset (n_p) = {min_subset!r}; valid: 1..{n} for {n} positions")
    out = np.zeros(maps.shape[1:])
    for k in range(min_subset, n + 1):
        for sub in itertools.combinations(range(n), k):
            out += np.prod(maps[list(sub)], axis=0)
    return out


def sigma_superposition_map(x: np.ndarray, y: np.ndarray, centres: np.ndarray, ranges: list[np.ndarray],
                            sigmas: list[np.ndarray], *, method: Method = "fast", wall: tuple | None = None) -> np.ndarray:
    """The paper's baseline (Fig. 1e): ``sum_{p, s} sigma_{p,s}(|x - p|)`` over the grid ``(y, x)``.

    Parameters
    ----------
    x, y : ndarray (nx,), (ny,)
        Grid, global frame, m.
    centres : ndarray (n_profiles, 2)
        Radar position of each profile (one per captured position/orientation).
    ranges, sigmas : list of ndarray (range_bin,)
        Uniformly spaced bin ranges (m) and ``sigma`` of each profile; linear
        interpolation in range, zero outside the profile, NaN treated as 0.
    method : {"fast", "exact"}
        ``fast``: profiles on the same radar position and range grid are summed
        first, then one numba pass; ``exact``: ``numpy.interp`` per profile.
    wall : tuple, optional
        A known wall (:func:`wall_range`): profiles are read at the electrical range.

    Examples
    --------
    >>> m = sigma_superposition_map(np.array([0.0, 1.5]), np.array([0.0]), np.zeros((1, 2)),
    ...                             [np.array([1.0, 2.0])], [np.array([2.0, 4.0])])
    >>> m.tolist()
    [[0.0, 3.0]]
    """
    if method not in ("fast", "exact"):
        raise ValueError(f"method={method!r}; valid: 'fast', 'exact'")
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    out = np.zeros((len(y), len(x)))
    if method == "exact":
        for c, r, s in zip(np.asarray(centres, float), ranges, sigmas):
            dx, dy = np.meshgrid(x - c[0], y - c[1])
            rho = np.sqrt(dx**2 + dy**2) if wall is None else wall_range(dx, dy, c, wall)
            out += np.interp(rho, r, np.nan_to_num(s), left=0.0, right=0.0)
        return out
    groups: dict[tuple, np.ndarray] = {}
    for c, r, s in zip(np.asarray(centres, float), ranges, sigmas):
        r = np.asarray(r, float)
        key = (float(c[0]), float(c[1]), float(r[0]), float(r[1] - r[0]), len(r))
        groups[key] = groups.get(key, 0.0) + np.nan_to_num(np.asarray(s, float))
    if not groups:
        return out
    keys = list(groups)
    k = np.array([kk[:4] for kk in keys])
    n_b = max(kk[4] for kk in keys)
    prof = np.zeros((len(keys), n_b))
    for i, kk in enumerate(keys):
        prof[i, : kk[4]] = groups[kk]
    _lookup_kernel(x, y, k[:, 0].copy(), k[:, 1].copy(), k[:, 2].copy(), k[:, 3].copy(), prof, 1, False,
                   NO_WALL if wall is None else tuple(float(v) for v in wall), out)
    return out


# ----------------------------------------------------------------------------- detections


def extract_people(intensity: np.ndarray, x: np.ndarray, y: np.ndarray, *, percentile: float = 99.0,
                   mode: Extraction = "regions", min_region_px: int = 1,
                   min_separation_m: float = 0.3) -> tuple[np.ndarray, np.ndarray, float]:
    """Threshold at the ``percentile`` of the map (``tau_I``, eq. 7) and turn what remains into estimates.

    Parameters
    ----------
    intensity : ndarray (ny, nx)
        The cumulative map ``S``.
    x, y : ndarray (nx,), (ny,)
        Grid coordinates (m, uniform spacing).
    mode : {"regions", "peaks"}
        ``regions``: one estimate per 8-connected region of ``S >= tau_I``, its
        intensity-weighted centroid.  ``peaks``: one estimate per local maximum of
        ``S`` above ``tau_I`` (maximum over a square of half-width ``min_separation_m``),
        refined by the weighted centroid of the above-threshold pixels of its
        region within ``min_separation_m / 2``; this splits a region that holds two
        people close together (documented alternative to the paper's set of pixels).
    min_region_px : int
        Regions with fewer pixels are dropped.

    Returns
    -------
    xy : ndarray (n, 2)
        Estimates in the global frame (m), strongest first.
    score : ndarray (n,)
        Peak intensity of each estimate.
    tau : float
        The threshold.

    Examples
    --------
    >>> m = np.zeros((5, 7)); m[1, 1] = 2.0; m[3, 5] = 1.0
    >>> xy, s, tau = extract_people(m, np.arange(7.0), np.arange(5.0), percentile=90)
    >>> xy.tolist(), s.tolist()
    ([[1.0, 1.0], [5.0, 3.0]], [2.0, 1.0])
    """
    m = np.asarray(intensity, float)
    if m.shape != (len(y), len(x)):
        raise ValueError(f"intensity has shape {m.shape!r}; expected (len(y), len(x)) = {(len(y), len(x))!r}")
    if mode not in ("regions", "peaks"):
        raise ValueError(f"mode={mode!r}; valid: 'regions', 'peaks'")
    tau = float(np.percentile(m, percentile))
    mask = (m >= tau) & (m > 0)
    labels, n = ndimage.label(mask, structure=np.ones((3, 3)))
    if n == 0:
        return np.zeros((0, 2)), np.zeros(0), tau
    size = np.bincount(labels.ravel(), minlength=n + 1)[1:]
    small = np.flatnonzero(size < min_region_px) + 1
    if len(small):
        labels[np.isin(labels, small)] = 0
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    res = abs(float(x[1] - x[0])) if len(x) > 1 else 1.0
    rad = max(int(round(min_separation_m / res)), 1)
    xy, score = [], []
    for lab, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None:
            continue
        if mode == "regions":
            w = np.where(labels[sl] == lab, m[sl], 0.0)
            tot = w.sum()
            if tot > 0:
                xy.append([float((w.sum(0) * x[sl[1]]).sum() / tot), float((w.sum(1) * y[sl[0]]).sum() / tot)])
                score.append(float(w.max()))
        else:
            for est, sc in _local_peaks(m, labels, lab, sl, x, y, rad):
                xy.append(est)
                score.append(sc)
    xy_a = np.asarray(xy, float).reshape(-1, 2)
    score_a = np.asarray(score, float)
    order = np.argsort(-score_a, kind="stable")
    return xy_a[order], score_a[order], tau


def _local_peaks(m, labels, lab, sl, x, y, rad):
    """Local maxima of region ``lab`` (square window of half-width ``rad`` px), merged closer than ``rad``."""
    ys = slice(max(sl[0].start - rad, 0), sl[0].stop + rad)
    xs = slice(max(sl[1].start - rad, 0), sl[1].stop + rad)
    sub = m[ys, xs]
    inside = labels[ys, xs] == lab
    is_max = (sub == ndimage.maximum_filter(sub, size=2 * rad + 1, mode="constant", cval=-np.inf)) & inside
    iy, ix = np.nonzero(is_max)
    kept: list[tuple[int, int]] = []
    for a, b in sorted(zip(iy.tolist(), ix.tolist()), key=lambda t: -sub[t]):
        if all((a - c) ** 2 + (b - d) ** 2 > rad**2 for c, d in kept):
            kept.append((a, b))
    half = max(rad // 2, 1)
    out = []
    for a, b in kept:
        wy = slice(max(a - half, 0), a + half + 1)
        wx = slice(max(b - half, 0), b + half + 1)
        w = np.where(inside[wy, wx], sub[wy, wx], 0.0)
        tot = w.sum()
        gx = x[xs][wx]
        gy = y[ys][wy]
        out.append(([float((w.sum(0) * gx).sum() / tot), float((w.sum(1) * gy).sum() / tot)], float(sub[a, b])))
    return out


def ring_intensity_at(points: np.ndarray, centres: np.ndarray, rings: list[np.ndarray], *, sigma: float,
                      min_subset: int, weights: list[np.ndarray] | None = None, wall: tuple | None = None) -> np.ndarray:
    """Eqs. 6-7 evaluated directly at ``points`` (n, 2), optionally with a weight per ring.

    ``I_p(x) = sum_j w_pj N(|x - p| - r_pj; sigma)`` and ``S = sum_{k >= n_p} e_k(I_1..I_P)``
    (the sum over subsets of products, by the elementary symmetric polynomials);
    ``weights=None`` is eq. 6 itself.  Exact numpy (no truncation at ``n_sigma``).

    Examples
    --------
    >>> c = np.array([[0.0, 0.0], [2.0, 0.0]])
    >>> s = ring_intensity_at(np.array([[1.0, 0.0]]), c, [np.array([1.0]), np.array([1.0])], sigma=0.05, min_subset=2)
    >>> round(float(s[0]) * (2 * np.pi * 0.05**2), 6)   # the product of two ring peaks 1 / (sqrt(2 pi) sigma)
    1.0
    """
    pts = np.asarray(points, float).reshape(-1, 2)
    n_pos = len(centres)
    inten = np.zeros((n_pos, len(pts)))
    for p, c in enumerate(np.asarray(centres, float)):
        r = np.asarray(rings[p], float).ravel()
        if not len(r):
            continue
        dx, dy = pts[:, 0] - c[0], pts[:, 1] - c[1]
        rho = np.hypot(dx, dy) if wall is None else wall_range(dx, dy, c, wall)
        g = np.exp(-((rho[:, None] - r[None]) ** 2) / (2 * sigma**2)) / (SQRT_2PI * sigma)
        inten[p] = g @ (np.ones(len(r)) if weights is None else np.asarray(weights[p], float))
    e = np.zeros((n_pos + 1, len(pts)))
    e[0] = 1.0
    for p in range(n_pos):
        e[1:] = e[1:] + inten[p] * e[:-1]  # right side evaluated first: e_k += I_p e_{k-1} with the old e
    return e[min_subset:].sum(0)


def explain_away(xy: np.ndarray, score: np.ndarray, tau: float, centres: np.ndarray, rings: list[np.ndarray], *,
                 sigma: float, min_subset: int, gain: float = 0.5, capture_m: float = 0.1,
                 wall: tuple | None = None) -> np.ndarray:
    """Sequential explain-away of person estimates (a CLEAN-style extension of eq. 7; indices kept, in order).

    The candidates are the estimates above ``tau_I`` (:func:`extract_people`).
    Repeatedly the candidate with the largest remaining intensity is accepted
    and every ring that passes within ``capture_m`` of it (``| |x - p| - r | <=
    capture_m``) has its weight multiplied by ``1 - gain``; a candidate's
    remaining intensity is its map peak ``score`` times ``S_w(x) / S(x)``
    (:func:`ring_intensity_at` with the current ring weights and with all
    weights 1).  The loop stops when no candidate's remaining intensity reaches
    ``tau``.

    Why: a ghost of eq. 7 is a point where rings of *different* people cross;
    once those people are accepted, the rings it is made of are explained and
    its intensity drops by ``(1 - gain)^k`` for ``k`` used rings.  A person
    whose ring is shared with a neighbour at the same range from one position
    (one peak for two people, eq. 4's window) loses only ``1 - gain`` and is
    kept: hence ``gain = 0.5`` rather than removing rings outright, which
    dropped such people (module docstring).  ``gain = 0`` keeps every candidate.

    Examples
    --------
    >>> c = np.array([[-1.0, 0.0], [1.0, 0.0]])
    >>> people = np.array([[0.0, 2.0], [0.0, 3.0]])
    >>> rings = [np.hypot(*(people - q).T) for q in c]
    >>> ghost = np.array([[0.0, -2.0]])          # the mirror image: on the same rings
    >>> cand = np.vstack([people, ghost]); sc = ring_intensity_at(cand, c, rings, sigma=0.05, min_subset=2)
    >>> explain_away(cand, sc, 0.5 * sc.min(), c, rings, sigma=0.05, min_subset=2).tolist()
    [0, 1]
    """
    cand = np.asarray(xy, float).reshape(-1, 2)
    score = np.asarray(score, float)
    if gain <= 0 or len(cand) == 0:
        return np.arange(len(cand))
    weights = [np.ones(len(np.ravel(r))) for r in rings]
    full = np.maximum(ring_intensity_at(cand, centres, rings, sigma=sigma, min_subset=min_subset, wall=wall), 1e-300)
    left = list(range(len(cand)))
    kept: list[int] = []
    while left:
        now = ring_intensity_at(cand[left], centres, rings, sigma=sigma, min_subset=min_subset, weights=weights,
                                wall=wall)
        value = score[left] * now / full[left]
        i = int(np.argmax(value))
        if value[i] < tau:
            break
        k = left.pop(i)
        kept.append(k)
        hit = ring_cover_matrix(cand[k], centres, rings, capture_m=capture_m, wall=wall)[0]
        for p, h in enumerate(np.split(hit, np.cumsum([len(w) for w in weights])[:-1])):
            weights[p][h] *= 1.0 - gain
    return np.asarray(kept, int)


def ring_cover_matrix(xy: np.ndarray, centres: np.ndarray, rings: list[np.ndarray], *, capture_m: float,
                      wall: tuple | None = None) -> np.ndarray:
    """Which rings pass through which estimates: bool ``(n_estimates, n_rings)``, rings of all positions in order.

    Ring ``j`` of position ``p`` passes through ``x`` when ``| |x - p| - r_pj | <= capture_m`` (with ``wall``,
    the electrical range of :func:`wall_range` instead of ``|x - p|``).

    Examples
    --------
    >>> c = np.array([[-1.0, 0.0], [1.0, 0.0]])
    >>> ring_cover_matrix(np.array([[0.0, 1.0]]), c, [np.array([1.414, 3.0]), np.array([1.4])], capture_m=0.05)
    array([[ True, False,  True]])
    """
    pts = np.asarray(xy, float).reshape(-1, 2)
    cols = []
    for p, c in enumerate(np.asarray(centres, float)):
        r = np.asarray(rings[p], float).ravel()
        dx, dy = pts[:, 0] - c[0], pts[:, 1] - c[1]
        rho = np.hypot(dx, dy) if wall is None else wall_range(dx, dy, c, wall)
        cols.append(np.abs(rho[:, None] - r[None]) <= capture_m)
    return np.concatenate(cols, axis=1) if cols else np.zeros((len(pts), 0), bool)


MAX_COVER_SEARCH = 12  # 2^12 subsets: ~6 ms; 2^16 took ~0.13 s


def explain_cover(xy: np.ndarray, score: np.ndarray, centres: np.ndarray, rings: list[np.ndarray], *,
                  capture_m: float, wall: tuple | None = None, method: Method = "fast") -> np.ndarray:
    """Person selection by the smallest ring cover (an extension of eq. 7; indices kept, strongest first).

    The candidates are the estimates above ``tau_I`` (:func:`extract_people`).
    Every ring of eq. 6 is the range of a breathing echo, so the people should
    explain the rings: the kept set is the *smallest* set of candidates whose
    rings (:func:`ring_cover_matrix`) include every ring that any candidate
    explains, and among the smallest such sets the one of largest summed
    intensity ``score``.  A ring-crossing ghost is made of rings the people
    already explain, so it adds nothing to a cover and is dropped, however
    strong its eq. 7 peak; a person who shares a ring with a neighbour (two
    people at one range from one position give one peak) still explains their
    other rings and stays.  Occam's razor on the measurements rather than the
    greedy order of :func:`explain_away`, which accepts a strong ghost first and
    then loses the people whose rings it used.  Rings that no candidate
    explains (multipath, clutter) do not count.

    ``method="fast"`` scores all ``2^n`` subsets at once (numpy); ``"exact"``
    enumerates them by size with :func:`itertools.combinations` (the twin).
    With more than ``MAX_COVER_SEARCH`` (12) candidates only the 12 strongest
    are searched and the others are added, strongest first, when they explain
    a ring the selection leaves unexplained (a greedy completion).

    Examples
    --------
    >>> c = np.array([[-1.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    >>> people = np.array([[-0.82, 3.55], [-0.81, 2.52], [-0.27, 3.07]])
    >>> rings = [np.hypot(*(people - q).T) for q in c]
    >>> ghost = np.array([[0.74, 3.06]])        # near a crossing of rings of three different people
    >>> cand = np.vstack([ghost, people]); sc = np.array([4.0, 3.0, 2.0, 1.0])
    >>> explain_cover(cand, sc, c, rings, capture_m=0.1).tolist()
    [1, 2, 3]
    """
    cand = np.asarray(xy, float).reshape(-1, 2)
    score = np.asarray(score, float).ravel()
    if len(cand) == 0:
        return np.zeros(0, int)
    order = np.argsort(-score, kind="stable")
    search, rest = order[:MAX_COVER_SEARCH], order[MAX_COVER_SEARCH:]
    cov = ring_cover_matrix(cand, centres, rings, capture_m=capture_m, wall=wall)
    m, sc = cov[search], score[search]
    want = m.any(0)
    n = len(search)
    if method == "exact":
        chosen: tuple[int, ...] = ()
        for k in range(n + 1):
            full = [s for s in itertools.combinations(range(n), k) if (m[list(s)].any(0) == want).all()]
            if full:
                chosen = max(full, key=lambda s: (sc[list(s)].sum(), -sum(1 << i for i in s)))
                break
        pick = np.array(chosen, int)
    else:
        subsets = ((np.arange(1 << n)[:, None] >> np.arange(n)[None]) & 1).astype(np.int32)
        covers = ((subsets @ m.astype(np.int32)) > 0) == want
        ok = covers.all(1)
        size = np.where(ok, subsets.sum(1), n + 1)
        total = np.where(size == size.min(), subsets @ sc, -np.inf)
        best = int(np.argmax(total))  # equal totals: the lowest binary index, as in the exact twin
        pick = np.flatnonzero(subsets[best])
    kept = list(search[pick])
    explained = cov[kept].any(0) if kept else np.zeros(cov.shape[1], bool)
    for i in rest:
        if (cov[i] & ~explained).any():
            kept.append(int(i))
            explained |= cov[i]
    return np.array(sorted(kept, key=lambda i: (-score[i], i)), int)


# ----------------------------------------------------------------------------- entry point

REQUIRED_VARS = ("iq", "captured", "frame_valid", "range_offset_m", "bin_length_m", "carrier_hz", "fps_hz",
                 "pose_xy", "pose_yaw_deg")


def _check_trial(trial: xr.Dataset, what: str) -> None:
    missing = [v for v in REQUIRED_VARS if v not in trial.variables]
    if missing:
        raise ValueError(f"{what} lacks variable(s) {missing!r}; an MPL input needs {list(REQUIRED_VARS)!r}")
    if "trial" in trial["iq"].dims:
        raise ValueError(f"{what} still has a 'trial' dim of size {trial.sizes['trial']!r}; pass ds.sel(trial=name)")
    want = {"radar", "pose", "orientation", "slow_time", "range_bin"}
    if set(trial["iq"].dims) != want:
        raise ValueError(f"{what} iq has dims {trial['iq'].dims!r}; expected {sorted(want)!r}")


def _profiles(trial: xr.Dataset, params: MplParams) -> xr.DataArray:
    """sigma (radar, pose, orientation, range_bin); NaN for cells not captured."""
    fps = float(np.unique(np.asarray(trial["fps_hz"].values))[0])
    sig = sigma_profile(trial["iq"], valid=trial["frame_valid"], fps_hz=fps, bandpass=params.bandpass,
                        band_hz=params.band_hz, order=params.bandpass_order, method=params.method)
    return sig.where(trial["captured"])


def _grid(params: MplParams, centres: np.ndarray, yaw_deg: float) -> tuple[np.ndarray, np.ndarray]:
    if params.extent_m is not None:
        x0, x1, y0, y1 = params.extent_m
        if not (x1 > x0 and y1 > y0):
            raise ValueError(f"extent_m={params.extent_m!r} must be (x_min, x_max, y_min, y_max) with min < max")
    else:
        a = np.deg2rad(yaw_deg)
        fwd = np.array([np.cos(a), np.sin(a)])
        side = np.array([-fwd[1], fwd[0]])
        pts = []
        for c in centres:
            for s in (-params.grid_margin_m, params.grid_margin_m):
                for f in (0.0, params.grid_depth_m):
                    pts.append(c + s * side + f * fwd)
        pts = np.array(pts)
        x0, y0 = pts.min(0)
        x1, y1 = pts.max(0)
    res = params.resolution_m
    n_cells = ((x1 - x0) / res + 1) * ((y1 - y0) / res + 1)
    if n_cells > 5e7:
        raise ValueError(f"grid of {n_cells:.3g} pixels at resolution_m={res!r} is too large; coarsen it or shrink extent_m")
    return np.arange(x0, x1 + res / 2, res), np.arange(y0, y1 + res / 2, res)


def mpl_localize(trial: xr.Dataset, params: MplParams, *, background: xr.Dataset | None = None) -> AlgorithmResult:
    """Locate breathing people from one trial of a UWB experiment (TTW paper, MPL algorithm).

    Parameters
    ----------
    trial : Dataset
        ``ds.sel(trial=t)`` of the SPEC section 3 UWB dataset: ``iq (radar, pose,
        orientation, slow_time, range_bin)`` complex baseband on the
        frame-counter grid, ``captured``, ``frame_valid``, ``range_offset_m``,
        ``bin_length_m``, ``carrier_hz``, ``fps_hz``, ``pose_xy (radar, pose, xy)``,
        ``pose_yaw_deg (radar, pose)``.  Only captured cells are used; every
        captured (radar, pose) is one radar position ``p``.  numpy or dask.
    params : MplParams
    background : Dataset, optional
        Empty-scene captures of the same layout (``ds.sel(trial="bg")``): their
        sigma floor is removed from the trial's (module docstring).

    Returns
    -------
    AlgorithmResult
        ``detections``: variants ``"mpl"`` and ``"sigma-superposition"`` (and
        ``"mpl-beam"`` with ``beam_weighted``) in the global frame, score = the
        estimate's peak intensity; ``maps``: Dataset (y, x) with one intensity map
        per variant (float32, attrs ``units``, ``long_name``, ``tau`` = its
        threshold, ``percentile``), ``radar_xy (position, xy)`` and attr
        ``params_json``; ``extra``: ``ranges_m`` (``Range(p)`` per
        ``"radar/pose"``, m) and ``sigma`` (the eq. 3 profiles, DataArray
        (radar, pose, orientation, range_bin), NaN where not captured).

    Notes
    -----
    TTW paper section III, eqs. 2-7; defaults and interpretations in the module docstring.
    """
    _check_trial(trial, "trial")
    if background is not None:
        _check_trial(background, "background")
    sig = _profiles(trial, params).compute()
    if background is not None:
        bg = _profiles(background, params).compute()
        sig = np.sqrt(np.maximum(sig**2 - bg.reindex_like(sig) ** 2, 0.0)).where(sig.notnull())
    geo = _peak_rings(trial, sig, params)
    centres = geo["centres"]
    x, y = _grid(params, centres, geo["mean_yaw_deg"])
    n_p = default_min_subset(len(centres)) if params.min_subset is None else params.min_subset
    if n_p > len(centres):
        raise ValueError(f"min_subset (n_p) = {n_p!r} but the trial has {len(centres)} captured radar positions; "
                         f"valid: 1..{len(centres)} or None (auto)")
    wall = known_wall(params, geo["mean_yaw_deg"])
    common = dict(sigma=params.sigma_i_m, min_subset=n_p, method=params.method, n_sigma=params.n_sigma, wall=wall)
    maps = {
        "mpl": ring_maps(x, y, centres, geo["rings"], **common)[0],
        "sigma-superposition": sigma_superposition_map(x, y, geo["profile_centres"], geo["profile_ranges"],
                                                       geo["profiles"], method=params.method, wall=wall),
    }
    if params.beam_weighted:
        maps["mpl-beam"] = ring_maps(x, y, centres, geo["all_rings"], ring_yaw_rad=geo["all_yaws"],
                                     beamwidth_deg=params.beamwidth_deg, back_lobe_db=params.back_lobe_db,
                                     **common)[0]
    explain = dict(rings=geo["rings"], min_subset=n_p, wall=wall)
    dets, ds = _package(maps, x, y, centres, params, explain)
    return AlgorithmResult(detections=dets, maps=ds, extra={"ranges_m": geo["ranges_m"], "sigma": sig})


def known_wall(params: MplParams, mean_yaw_deg: float) -> tuple | None:
    """The ``wall`` tuple of :func:`ring_maps` from ``params.wall_*`` (None without ``wall_distance_m``).

    Examples
    --------
    >>> w = known_wall(MplParams(wall_distance_m=1.2), 90.0)
    >>> [round(v, 4) for v in w]
    [0.0, 1.0, 1.2, 0.25, 1.7321]
    """
    if params.wall_distance_m is None:
        return None
    a = np.deg2rad(mean_yaw_deg if params.wall_normal_deg is None else params.wall_normal_deg)
    return (float(np.cos(a)), float(np.sin(a)), float(params.wall_distance_m), float(params.wall_thickness_m),
            float(np.sqrt(params.wall_eps_r)))


LONG_NAMES = {
    "mpl": "MPL cumulative intensity (TTW eq. 7)",
    "sigma-superposition": "superposition of sigma profiles (TTW Fig. 1e)",
    "mpl-beam": "beam-weighted MPL intensity (extension)",
}


def _peak_rings(trial: xr.Dataset, sig: xr.DataArray, params: MplParams) -> dict:
    """Eqs. 4-5 for every captured position: ring radii (union over orientations), plus what the
    beam-weighted variant and the sigma baseline need."""
    captured = np.asarray(trial["captured"].values, bool)
    cells = np.argwhere(captured)
    if len(cells) == 0:
        raise ValueError("trial has no captured cell (captured is false everywhere); nothing to localize")
    pose_xy = np.asarray(trial["pose_xy"].values, float)
    pose_yaw = np.asarray(trial["pose_yaw_deg"].values, float)
    orients = np.asarray(trial["orientation"].values, float)
    offsets = np.asarray(trial["range_offset_m"].broadcast_like(trial["captured"]).values, float)
    bin_len = np.asarray(trial["bin_length_m"].values, float)
    sig_v = np.asarray(sig.values, float)
    max_r = np.inf if params.max_range_m is None else params.max_range_m
    positions = sorted({(int(r), int(p)) for r, p, _ in cells})
    out: dict = {"rings": [], "all_rings": [], "all_yaws": [], "profile_ranges": [], "profiles": [],
                 "profile_centres": [], "ranges_m": {}}
    for r, p in positions:
        per_o, per_yaw = [], []
        strongest = float(np.nanmax(np.where(captured[r, p][:, None], sig_v[r, p], np.nan), initial=0.0))
        for o in np.flatnonzero(captured[r, p]):
            rng_m = offsets[r, p, o] + np.arange(sig_v.shape[-1]) * bin_len[r]
            d = rng_m[peak_set(sig_v[r, p, o], window=params.window_bins, min_ratio=params.peak_min_ratio,
                               rel_max=params.peak_rel_max, reference=strongest)]
            d = d[(d >= params.min_range_m) & (d <= max_r)]
            per_o.append(d)
            per_yaw.append(np.full(len(d), np.deg2rad(pose_yaw[r, p] + orients[o])))
            out["profile_ranges"].append(rng_m)
            out["profiles"].append(sig_v[r, p, o])
            out["profile_centres"].append(pose_xy[r, p])
        out["rings"].append(range_union(per_o))
        out["all_rings"].append(np.concatenate(per_o))
        out["all_yaws"].append(np.concatenate(per_yaw))
        out["ranges_m"][f"{trial['radar'].values[r]}/{p}"] = out["rings"][-1].tolist()
    out["centres"] = np.array([pose_xy[r, p] for r, p in positions])
    out["profile_centres"] = np.array(out["profile_centres"])
    yaws = np.deg2rad([pose_yaw[r, p] for r, p in positions])
    out["mean_yaw_deg"] = float(np.rad2deg(np.angle(np.mean(np.exp(1j * yaws)))))
    return out


def _package(maps: dict, x: np.ndarray, y: np.ndarray, centres: np.ndarray,
             params: MplParams, explain: dict | None = None) -> tuple[list[Detection], xr.Dataset]:
    """Threshold and extract every variant's map (``mpl``: then :func:`explain_cover` or :func:`explain_away`);
    build the maps Dataset."""
    dets, out_vars = [], {}
    for variant, m in maps.items():
        xy, score, tau = extract_people(m, x, y, percentile=params.percentile, mode=params.extraction,
                                        min_region_px=params.min_region_px, min_separation_m=params.min_separation_m)
        capture = params.explain_capture_sigma * params.sigma_i_m
        if variant == "mpl" and params.min_score_rel > 0 and len(score):
            strong = score >= params.min_score_rel * score.max()
            xy, score = xy[strong], score[strong]
        if variant == "mpl" and explain is not None and params.explain == "cover":
            keep = explain_cover(xy, score, centres, explain["rings"], capture_m=capture, wall=explain["wall"],
                                 method=params.method)
            xy, score = xy[keep], score[keep]
        elif variant == "mpl" and explain is not None and params.explain == "greedy" and params.explain_gain > 0:
            keep = explain_away(xy, score, tau, centres, explain["rings"], sigma=params.sigma_i_m,
                                min_subset=explain["min_subset"], gain=params.explain_gain, capture_m=capture,
                                wall=explain["wall"])
            xy, score = xy[keep], score[keep]
        dets += [Detection(variant, float(a), float(b), float(sc), "intensity") for (a, b), sc in zip(xy, score)]
        unit = "1" if variant == "sigma-superposition" else "m-k (k = subset size; eq. 7 sums k >= n_p)"
        out_vars[variant] = xr.DataArray(m.astype(np.float32), dims=("y", "x"), attrs={
            "units": unit, "long_name": LONG_NAMES[variant], "tau": tau, "percentile": params.percentile})
    ds = xr.Dataset(out_vars, coords={
        "x": ("x", x, {"units": "m", "long_name": "global x"}),
        "y": ("y", y, {"units": "m", "long_name": "global y"})})
    ds["radar_xy"] = xr.DataArray(centres, dims=("position", "xy"), attrs={"units": "m", "long_name": "radar positions"})
    ds.attrs["params_json"] = params.model_dump_json()
    return dets, ds

