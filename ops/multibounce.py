"""Single-, double- and triple-bounce matched filters (Hydra eqs. 4, 9, 10).

All three estimators are the SPEC section 1 matched filter of a hypothesised
propagation path, summed over receivers and combined over transmitters with
the known TX weights::

    sigma(path) = (1 / W) sum_r sum_n y[r, n] conj( sum_t w_t model_n(L_tr) )

with ``model_n(L) = exp(+j 2 pi (f_n tau - S tau^2 / 2))``, ``tau = L / c``
and the exact per-element path lengths (near field, no far-field steering
vectors):

* single bounce (eq. 4), pixel ``p``:      ``L_tr = |tx_t - p| + |p - rx_r|``
* double bounce (eq. 9), anchor ``a``:     ``L_tr = |tx_t - a| + |a - p| + |p - rx_r|``
* triple bounce (eq. 10), anchors ``a, b``: ``L_tr = |tx_t - a| + |a - p| + |p - b| + |b - rx_r|``

(``a`` in S1 is the transmit-side anchor, ``b`` the receive-side anchor, ``p``
the pixel.)  The sum over ``t`` of ``w_t model(L_tr)`` is the near-field form
of the paper's ``a_TX^T(theta_p) w_TX e^{-j omega d / c}`` and the sum over
``r`` its receive beamformer; the paper's ``exp(+j omega d / c)`` estimators
are conjugated because its data model has the opposite sign (SPEC section 1).
No ``1 / R`` or array-gain normalisation is applied.

Two implementations of every estimator:

* ``method="exact"``: the direct per-frequency sum, evaluated in float64 by
  Horner's rule (``sum_n y[n] z^n`` with ``z = exp(-j 2 pi S tau / fs)``, an
  exact rewrite of the sum) for every (point, anchor, t, r).
* ``method="fast"``: zero-padded range FFT (upsampling ``U``, default 8), a
  band-centre carrier reference and 4-tap Keys cubic interpolation of the
  range profiles (``/work/shared/reference/performance.md`` section 1).  For
  double and triple bounce the fixed legs are folded into the profiles before
  the FFT ("pre-filtering"), so per pixel the double bounce needs one profile
  look-up per (anchor, rx) and the triple bounce one per anchor pair instead
  of one per (anchor, tx, rx).  The chirp term ``S tau^2 / 2`` couples the
  legs; its coupling is handled to first order in the element offsets (and
  second order for the receive array of the double bounce), which leaves
  phase errors below 1e-4 rad for paths of up to 50 m and apertures of
  10 cm at 100 MHz/us.  The first-order coupling is a second profile ``P1``
  needed at the same fractional bin ``m = kappa B`` as the main one, times the
  path length ``B = m / kappa``; it is folded into the main table at the
  integer bins (:func:`_tables`), so each look-up reads one table.
  Fast and exact agree to about 2e-4 of the map peak.

Notes
-----
Hydra (Mehrotra et al., MobiCom 2024) eqs. (4), (9), (10).  Interpretations:
the paper writes far-field steering vectors; we use exact near-field element
distances, as SPEC section 1 asks.  Points may lie anywhere, including behind
the radar (triple bounce covers 360 deg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numba as nb
import numpy as np
import scipy.fft

from radarflow.schemas.conventions import C, fmcw_model

Method = Literal["fast", "exact"]
METHODS: tuple[str, ...] = ("fast", "exact")
_OFF = 2  # table offset: the cubic taps of bin i are table[i - 1 + _OFF .. i + 2 + _OFF]
_BLOCK = 256  # pixels per parallel job in the fast kernels
_BLOCK_B = 64  # pixels per job of the multi-beam single-bounce kernel (its per-beam phasors stay in L2)
_EXACT_BLOCK = 16


@dataclass(frozen=True)
class Chirp:
    """FMCW chirp parameters of one TX configuration (SPEC section 3 names).

    Attributes
    ----------
    start_freq_hz, slope_hz_per_s, sample_rate_hz, adc_start_s : float
        ``f0`` (Hz), ``S`` (Hz/s), complex ``fs`` (Hz), ``t_adc`` (s).
    n_sample : int
        Samples per chirp ``W``.
    """

    start_freq_hz: float
    slope_hz_per_s: float
    sample_rate_hz: float
    adc_start_s: float
    n_sample: int

    @property
    def first_freq_hz(self) -> float:
        """``f_0 + S t_adc``: frequency of sample 0."""
        return self.start_freq_hz + self.slope_hz_per_s * self.adc_start_s

    @property
    def ref_freq_hz(self) -> float:
        """Frequency of the band centre ``n_c = (W - 1) / 2`` (the fast kernels' carrier)."""
        return self.first_freq_hz + self.slope_hz_per_s * (self.n_sample - 1) / 2 / self.sample_rate_hz

    def sample_times(self) -> np.ndarray:
        """``t_n = t_adc + n / fs`` (s), shape (W,)."""
        return self.adc_start_s + np.arange(self.n_sample) / self.sample_rate_hz


@dataclass(frozen=True)
class Elements:
    """Antenna element positions in the radar-local frame (m): ``tx_pos`` (T, 2), ``rx_pos`` (R, 2)."""

    tx_pos: np.ndarray
    rx_pos: np.ndarray


@dataclass(frozen=True)
class PolarGrid:
    """Range-azimuth grid in the radar-local frame (azimuth = atan2(y, x), degrees)."""

    range_m: np.ndarray
    azimuth_deg: np.ndarray

    @classmethod
    def regular(cls, range_min_m: float, range_max_m: float, range_step_m: float,
                azimuth_min_deg: float, azimuth_max_deg: float, azimuth_step_deg: float) -> PolarGrid:
        """Closed ranges ``[min, max]`` (up to round-off) with the given steps.

        Examples
        --------
        >>> g = PolarGrid.regular(0.3, 8.0, 0.06, -90, 90, 1)
        >>> g.shape
        (129, 181)
        """
        nr = int(math.floor((range_max_m - range_min_m) / range_step_m + 1e-9)) + 1
        na = int(math.floor((azimuth_max_deg - azimuth_min_deg) / azimuth_step_deg + 1e-9)) + 1
        return cls(range_min_m + range_step_m * np.arange(nr), azimuth_min_deg + azimuth_step_deg * np.arange(na))

    @property
    def shape(self) -> tuple[int, int]:
        return (len(self.range_m), len(self.azimuth_deg))

    def xy(self) -> np.ndarray:
        """Pixel centres (n_range, n_azimuth, 2), local frame, m."""
        r = np.asarray(self.range_m, float)[:, None]
        a = np.deg2rad(np.asarray(self.azimuth_deg, float))[None, :]
        return np.stack(np.broadcast_arrays(r * np.cos(a), r * np.sin(a)), axis=-1)


# ----------------------------------------------------------------------------- path lengths (numpy)


def _dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.hypot(a[..., 0] - b[..., 0], a[..., 1] - b[..., 1])


def path_lengths(points: np.ndarray, elements: Elements, *, tx_anchor: np.ndarray | None = None,
                 rx_anchor: np.ndarray | None = None) -> np.ndarray:
    """Exact per-element path lengths (P, T, R), m.

    Single bounce without anchors; ``tx_anchor`` (2,) adds the leg
    ``tx -> a -> p`` (double bounce); ``rx_anchor`` (2,) adds ``p -> b -> rx``
    (triple bounce with both).
    """
    p = np.asarray(points, float).reshape(-1, 2)
    tx, rx = np.asarray(elements.tx_pos, float), np.asarray(elements.rx_pos, float)
    if tx_anchor is None:
        lt = _dist(p[:, None, :], tx[None, :, :])
    else:
        a = np.asarray(tx_anchor, float)
        lt = _dist(tx, a[None])[None, :] + _dist(p, a[None])[:, None]
    if rx_anchor is None:
        lr = _dist(p[:, None, :], rx[None, :, :])
    else:
        b = np.asarray(rx_anchor, float)
        lr = _dist(rx, b[None])[None, :] + _dist(p, b[None])[:, None]
    return lt[:, :, None] + lr[:, None, :]


def model_vectors(lengths: np.ndarray, tx_weights: np.ndarray, chirp: Chirp) -> np.ndarray:
    """SPEC section 1 IF vectors ``sum_t w_t model_n(L[p, t, r])`` of paths ``lengths`` (P, T, R), m: (P, R, W).

    The model the matched filters correlate with (:func:`matched_filter_numpy`), and the forward model of
    a unit point echo when ``lengths`` come from :func:`path_lengths`.
    """
    model = fmcw_model(np.asarray(lengths, float), chirp.sample_times(), chirp.start_freq_hz, chirp.slope_hz_per_s)
    return np.einsum("t,ptrn->prn", np.asarray(tx_weights, complex), model)


def matched_filter_numpy(y: np.ndarray, tx_weights: np.ndarray, chirp: Chirp, lengths: np.ndarray,
                         *, tile: int = 256) -> np.ndarray:
    """The straightforward numpy evaluation of the SPEC section 1 sum (reference).

    ``y`` (R, W), ``tx_weights`` (T,), ``lengths`` (P, T, R) in m; returns (P,)
    complex128 ``(1/W) sum_r sum_n y[r,n] conj(sum_t w_t model_n(L[p,t,r]))``
    built from :func:`radarflow.schemas.conventions.fmcw_model`.
    """
    lengths = np.asarray(lengths, float)
    out = np.empty(lengths.shape[0], complex)
    for s in range(0, lengths.shape[0], tile):
        combined = model_vectors(lengths[s:s + tile], tx_weights, chirp)  # (p, R, W)
        out[s:s + tile] = np.einsum("rn,prn->p", y, combined.conj()) / chirp.n_sample
    return out


# ----------------------------------------------------------------------------- numba helpers


@nb.njit(inline="always", fastmath=True)
def _cis(x):
    """(cos 2 pi x, sin 2 pi x) for x in cycles: quadrant reduction + Taylor, error < 3e-8.

    Branch-free and integer-free (the quadrant ``q`` in {-1, 0, 1, 2} stays a float and is
    applied by selects), so that it vectorises on AVX2, which has no float64 -> int64 conversion.
    """
    x = x - np.floor(x + 0.5)  # np.floor stays float (math.floor returns an int in numba)
    q = np.floor(4.0 * x + 0.5)
    t = 2.0 * math.pi * (x - 0.25 * q)
    t2 = t * t
    s = t * (1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0))))
    c = 1.0 - t2 / 2.0 * (1.0 - t2 / 12.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0)))
    even = 1.0 - abs(q)  # q = 0: +1, q = 2: -1 (cos, sin) -> sign * (c, s)
    odd = abs(q) == 1.0  # q = +-1: (cos, sin) = (-q s, q c)
    return (-q * s if odd else even * c), (q * c if odd else even * s)


# The fast kernels work on blocks of pixels (_BLOCK, _BLOCK_B) and loop over the pixels innermost.  Every
# (pixel, look-up) is split in two passes: pass 1 (distances, bin index, Keys weights, carrier
# phasors) is branch- and integer-free except for an int32 conversion, so LLVM vectorises it on AVX2;
# pass 2 is the data-dependent gather + multiply-accumulate, which stays scalar (AVX2 gathers are
# slower than scalar loads on the machines measured).  Keeping the two apart is what lets pass 1
# vectorise at all: with the gathers in the same loop LLVM leaves the whole loop scalar.


@nb.njit(inline="always", fastmath=True)
def _weights(m, inv_w, idx, w0, w1, w2, w3, j):
    """Pass 1 of a Keys look-up at fractional bin ``m``: bin, fraction and the four (scaled) tap weights."""
    i = np.int32(m)  # int32: AVX2 has no packed float64 -> int64 conversion
    f = m - i
    f2 = f * f
    f3 = f2 * f
    w0[j] = 0.5 * (-f3 + 2.0 * f2 - f) * inv_w
    w1[j] = 0.5 * (3.0 * f3 - 5.0 * f2 + 2.0) * inv_w
    w2[j] = 0.5 * (-3.0 * f3 + 4.0 * f2 + f) * inv_w
    w3[j] = 0.5 * (f3 - f2) * inv_w
    idx[j] = i


@nb.njit(inline="always", fastmath=True)
def _gather(tb, idx, w0, w1, w2, w3, j):
    """Pass 2 of a look-up: the Keys value of the interleaved (re, im) table row ``tb`` at the bin and
    weights that pass 1 (:func:`_weights`) stored for pixel ``j``."""
    q = 2 * (idx[j] - 1 + _OFF)
    return (w0[j] * tb[q] + w1[j] * tb[q + 2] + w2[j] * tb[q + 4] + w3[j] * tb[q + 6],
            w0[j] * tb[q + 1] + w1[j] * tb[q + 3] + w2[j] * tb[q + 5] + w3[j] * tb[q + 7])


@nb.njit(parallel=True, fastmath=True, cache=True)
def _single_fast_beams(tab, kappa, px, py, tx, cwre, cwim, rx, fr, sq, inv_w, out):
    """Eq. (4) for B beams of one chirp at once: ``tab`` (B, R, 2K), ``cwre/cwim`` (B, T), ``out`` (B, P).

    The geometry (element distances, carrier phasors, Keys weights) is the same for every beam,
    so pass 1 runs once per block and only the table gathers run per beam.  Also the kernel of
    :func:`single_bounce` (B = 1: within 1.5 % of a kernel without the beam axis).
    """
    n_b = tab.shape[0]
    n_p = px.size
    n_t = tx.shape[0]
    n_r = rx.shape[0]
    n_blk = (n_p + _BLOCK_B - 1) // _BLOCK_B
    for blk in nb.prange(n_blk):
        p0 = blk * _BLOCK_B
        n = min(n_p, p0 + _BLOCK_B) - p0
        xs = px[p0:p0 + n]
        ys = py[p0:p0 + n]
        dbar = np.empty(_BLOCK_B)
        mt = np.empty((n_t, _BLOCK_B))
        ptr = np.empty((n_t, _BLOCK_B))
        pti = np.empty((n_t, _BLOCK_B))
        atr = np.empty((n_b, n_t, _BLOCK_B))
        ati = np.empty((n_b, n_t, _BLOCK_B))
        mr = np.empty(_BLOCK_B)
        crr = np.empty(_BLOCK_B)
        cri = np.empty(_BLOCK_B)
        totr = np.zeros((n_b, _BLOCK_B))
        toti = np.zeros((n_b, _BLOCK_B))
        accr = np.empty(_BLOCK_B)
        acci = np.empty(_BLOCK_B)
        idx = np.empty((n_t, _BLOCK_B), np.int32)
        w0 = np.empty((n_t, _BLOCK_B))
        w1 = np.empty((n_t, _BLOCK_B))
        w2 = np.empty((n_t, _BLOCK_B))
        w3 = np.empty((n_t, _BLOCK_B))
        for j in range(n):
            dbar[j] = math.sqrt(xs[j] ** 2 + ys[j] ** 2)
        for t in range(n_t):
            for j in range(n):
                d = math.sqrt((xs[j] - tx[t, 0]) ** 2 + (ys[j] - tx[t, 1]) ** 2)
                u = d - dbar[j]
                mt[t, j] = kappa * d
                ptr[t, j], pti[t, j] = _cis(-fr * d + sq * (2.0 * dbar[j] * dbar[j] + 4.0 * dbar[j] * u + u * u))
            for b in range(n_b):
                for j in range(n):
                    atr[b, t, j] = cwre[b, t] * ptr[t, j] - cwim[b, t] * pti[t, j]
                    ati[b, t, j] = cwre[b, t] * pti[t, j] + cwim[b, t] * ptr[t, j]
        for r in range(n_r):
            for j in range(n):
                d = math.sqrt((xs[j] - rx[r, 0]) ** 2 + (ys[j] - rx[r, 1]) ** 2)
                u = d - dbar[j]
                mr[j] = kappa * d
                crr[j], cri[j] = _cis(-fr * d + sq * (2.0 * dbar[j] * dbar[j] + 4.0 * dbar[j] * u + u * u))
            for t in range(n_t):
                for j in range(n):
                    _weights(mt[t, j] + mr[j], 1.0, idx[t], w0[t], w1[t], w2[t], w3[t], j)
            for b in range(n_b):
                tb = tab[b, r]
                for j in range(n):
                    accr[j] = 0.0
                    acci[j] = 0.0
                for t in range(n_t):
                    it, a0, a1, a2, a3 = idx[t], w0[t], w1[t], w2[t], w3[t]
                    br, bi = atr[b, t], ati[b, t]
                    for j in range(n):
                        vr, vi = _gather(tb, it, a0, a1, a2, a3, j)
                        accr[j] += vr * br[j] - vi * bi[j]
                        acci[j] += vr * bi[j] + vi * br[j]
                for j in range(n):
                    totr[b, j] += accr[j] * crr[j] - acci[j] * cri[j]
                    toti[b, j] += accr[j] * cri[j] + acci[j] * crr[j]
        for b in range(n_b):
            for j in range(n):
                out[b, p0 + j] = complex(totr[b, j] * inv_w, toti[b, j] * inv_w)


@nb.njit(parallel=True, fastmath=True, cache=True)
def _double_fast(tab, kappa, px, py, anc, abar, rx, fr, sq, sc2, inv_w, keep, out_c, out_abs):
    n_p = px.size
    n_k = anc.shape[0]
    n_r = rx.shape[0]
    n_blk = (n_p + _BLOCK - 1) // _BLOCK
    for blk in nb.prange(n_blk):
        p0 = blk * _BLOCK
        n = min(n_p, p0 + _BLOCK) - p0
        xs = px[p0:p0 + n]
        ys = py[p0:p0 + n]
        cbar = np.empty(_BLOCK)
        crd = np.empty((n_r, _BLOCK))
        eps = np.empty((n_r, _BLOCK))
        crr = np.empty((n_r, _BLOCK))
        cri = np.empty((n_r, _BLOCK))
        bk = np.empty(_BLOCK)
        gk = np.empty(_BLOCK)
        accr = np.empty(_BLOCK)
        acci = np.empty(_BLOCK)
        sabs = np.zeros(_BLOCK)
        idx = np.empty(_BLOCK, np.int32)
        w0 = np.empty(_BLOCK)
        w1 = np.empty(_BLOCK)
        w2 = np.empty(_BLOCK)
        w3 = np.empty(_BLOCK)
        wrs = np.empty(_BLOCK)
        wis = np.empty(_BLOCK)
        for j in range(n):
            cbar[j] = math.sqrt(xs[j] ** 2 + ys[j] ** 2)
        for r in range(n_r):
            for j in range(n):
                d = math.sqrt((xs[j] - rx[r, 0]) ** 2 + (ys[j] - rx[r, 1]) ** 2)
                crd[r, j] = d
                eps[r, j] = d - cbar[j]
                crr[r, j], cri[r, j] = _cis(-fr * d + sq * d * d)
        for k in range(n_k):
            for j in range(n):
                b = math.sqrt((xs[j] - anc[k, 0]) ** 2 + (ys[j] - anc[k, 1]) ** 2)
                bk[j] = b
                gk[j] = 2.0 * math.pi * sc2 * (abar[k] + b)
                accr[j] = 0.0
                acci[j] = 0.0
            for r in range(n_r):
                row = k * n_r + r
                tb = tab[row]
                for j in range(n):  # pass 1: vectorised
                    _weights(kappa * (bk[j] + crd[r, j]), 1.0, idx, w0, w1, w2, w3, j)
                    xe = gk[j] * eps[r, j]
                    er = 1.0 - 0.5 * xe * xe
                    wrs[j] = crr[r, j] * er - cri[r, j] * xe
                    wis[j] = crr[r, j] * xe + cri[r, j] * er
                for j in range(n):  # pass 2: gathers
                    vr, vi = _gather(tb, idx, w0, w1, w2, w3, j)
                    accr[j] += vr * wrs[j] - vi * wis[j]
                    acci[j] += vr * wis[j] + vi * wrs[j]
            for j in range(n):
                b = bk[j]
                ckr, cki = _cis(-(fr - sc2 * abar[k]) * b + sq * b * b + sc2 * (abar[k] + b) * cbar[j])
                zr = (accr[j] * ckr - acci[j] * cki) * inv_w
                zi = (accr[j] * cki + acci[j] * ckr) * inv_w
                accr[j] = zr
                acci[j] = zi
                sabs[j] += math.sqrt(zr * zr + zi * zi)
            if keep:
                for j in range(n):
                    out_c[k, p0 + j] = complex(accr[j], acci[j])
        for j in range(n):
            out_abs[p0 + j] = sabs[j] / n_k


@nb.njit(parallel=True, fastmath=True, cache=True)
def _triple_fast(tab, kappa, px, py, upos, ia, ib, ebar, fr, sq, sc2, inv_w, keep, out_c, out_abs):
    """``upos`` (U, 2): the distinct anchors; pair ``k`` is ``(upos[ia[k]], upos[ib[k]])``.

    The anchor-pixel distances are computed once per distinct anchor (12 instead of 72 square
    roots per pixel for S1 x S2 with |S1| = |S2| = 6).
    """
    n_p = px.size
    n_k = ia.size
    n_u = upos.shape[0]
    n_blk = (n_p + _BLOCK - 1) // _BLOCK
    for blk in nb.prange(n_blk):
        p0 = blk * _BLOCK
        n = min(n_p, p0 + _BLOCK) - p0
        xs = px[p0:p0 + n]
        ys = py[p0:p0 + n]
        dist = np.empty((n_u, _BLOCK))
        sabs = np.zeros(_BLOCK)
        idx = np.empty(_BLOCK, np.int32)
        w0 = np.empty(_BLOCK)
        w1 = np.empty(_BLOCK)
        w2 = np.empty(_BLOCK)
        w3 = np.empty(_BLOCK)
        cr = np.empty(_BLOCK)
        ci = np.empty(_BLOCK)
        for u in range(n_u):
            ux, uy = upos[u, 0], upos[u, 1]
            for j in range(n):
                dist[u, j] = math.sqrt((xs[j] - ux) ** 2 + (ys[j] - uy) ** 2)
        for k in range(n_k):
            da = dist[ia[k]]
            db = dist[ib[k]]
            fk = fr - sc2 * ebar[k]
            for j in range(n):  # pass 1: vectorised
                b = da[j] + db[j]
                _weights(kappa * b, inv_w, idx, w0, w1, w2, w3, j)
                cr[j], ci[j] = _cis(-fk * b + sq * b * b)
            tb = tab[k]
            for j in range(n):  # pass 2: gathers
                vr, vi = _gather(tb, idx, w0, w1, w2, w3, j)
                zr = vr * cr[j] - vi * ci[j]
                zi = vr * ci[j] + vi * cr[j]
                cr[j] = zr
                ci[j] = zi
            for j in range(n):
                sabs[j] += math.sqrt(cr[j] * cr[j] + ci[j] * ci[j])
            if keep:
                for j in range(n):
                    out_c[k, p0 + j] = complex(cr[j], ci[j])
        for j in range(n):
            out_abs[p0 + j] = sabs[j] / n_k


@nb.njit(parallel=True, cache=True)
def _exact(yre, yim, tx, cwre, cwim, rx, px, py, ta, ra, tx_mode, rx_mode, f1c, sc2, sfc, inv_w, out):
    """Direct sum, float64, Horner over samples; one job = (block of points, anchor)."""
    n_p = px.size
    n_k = out.shape[0]
    n_t = tx.shape[0]
    n_r = rx.shape[0]
    n_w = yre.shape[1]
    n_blk = (n_p + _EXACT_BLOCK - 1) // _EXACT_BLOCK
    two_pi = 2.0 * math.pi
    for job in nb.prange(n_blk * n_k):
        blk = job // n_k
        k = job % n_k
        p0 = blk * _EXACT_BLOCK
        nb_ = min(n_p, p0 + _EXACT_BLOCK) - p0
        accr = np.zeros(_EXACT_BLOCK)
        acci = np.zeros(_EXACT_BLOCK)
        hr = np.empty(_EXACT_BLOCK)
        hi = np.empty(_EXACT_BLOCK)
        zr = np.empty(_EXACT_BLOCK)
        zi = np.empty(_EXACT_BLOCK)
        cr = np.empty(_EXACT_BLOCK)
        ci = np.empty(_EXACT_BLOCK)
        for t in range(n_t):
            for r in range(n_r):
                for j in range(nb_):
                    x = px[p0 + j]
                    y = py[p0 + j]
                    if tx_mode == 0:
                        lt = math.hypot(x - tx[t, 0], y - tx[t, 1])
                    else:
                        lt = math.hypot(ta[k, 0] - tx[t, 0], ta[k, 1] - tx[t, 1]) + math.hypot(x - ta[k, 0], y - ta[k, 1])
                    if rx_mode == 0:
                        lr = math.hypot(x - rx[r, 0], y - rx[r, 1])
                    else:
                        lr = math.hypot(x - ra[k, 0], y - ra[k, 1]) + math.hypot(ra[k, 0] - rx[r, 0], ra[k, 1] - rx[r, 1])
                    length = lt + lr
                    a = -two_pi * sfc * length
                    zr[j] = math.cos(a)
                    zi[j] = math.sin(a)
                    ph = -two_pi * (f1c * length - 0.5 * sc2 * length * length)
                    c = math.cos(ph)
                    s = math.sin(ph)
                    cr[j] = c * cwre[t] - s * cwim[t]
                    ci[j] = c * cwim[t] + s * cwre[t]
                    hr[j] = yre[r, n_w - 1]
                    hi[j] = yim[r, n_w - 1]
                for n in range(n_w - 2, -1, -1):
                    sr = yre[r, n]
                    si = yim[r, n]
                    for j in range(nb_):
                        a_ = hr[j]
                        b_ = hi[j]
                        hr[j] = a_ * zr[j] - b_ * zi[j] + sr
                        hi[j] = a_ * zi[j] + b_ * zr[j] + si
                for j in range(nb_):
                    accr[j] += hr[j] * cr[j] - hi[j] * ci[j]
                    acci[j] += hr[j] * ci[j] + hi[j] * cr[j]
        for j in range(nb_):
            out[k, p0 + j] = complex(accr[j] * inv_w, acci[j] * inv_w)


# ----------------------------------------------------------------------------- shared preparation


def _check(y: np.ndarray, tx_weights: np.ndarray, elements: Elements, chirp: Chirp, method: str) -> None:
    if method not in METHODS:
        raise ValueError(f"method {method!r} is not known; valid methods: {', '.join(METHODS)}")
    n_r, n_t = len(elements.rx_pos), len(elements.tx_pos)
    if y.ndim != 2 or y.shape != (n_r, chirp.n_sample):
        raise ValueError(f"y has shape {y.shape!r}; expected (rx, sample) = {(n_r, chirp.n_sample)!r}")
    if tx_weights.shape != (n_t,):
        raise ValueError(f"tx_weights has shape {tx_weights.shape!r}; expected (tx,) = {(n_t,)!r}")


def _active(tx_weights: np.ndarray, elements: Elements) -> tuple[np.ndarray, np.ndarray]:
    w = np.asarray(tx_weights, complex)
    on = np.abs(w) > 0
    if not on.any():
        raise ValueError("tx_weights are all zero: this configuration transmits nothing")
    return np.asarray(elements.tx_pos, float)[on], w[on]


def _points(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    pts = np.asarray(points, float)
    if pts.shape[-1] != 2:
        raise ValueError(f"points have shape {pts.shape!r}; the last axis must hold (x, y)")
    flat = pts.reshape(-1, 2)
    return np.ascontiguousarray(flat[:, 0]), np.ascontiguousarray(flat[:, 1]), pts.shape[:-1]


def _constants(chirp: Chirp, upsample: int) -> tuple[int, float, float, float, float]:
    n_fft = int(upsample) * chirp.n_sample
    if upsample < 2:
        raise ValueError(f"upsample is {upsample!r}; it must be an integer >= 2 (8 keeps the error near 1e-4)")
    s = chirp.slope_hz_per_s
    kappa = s * n_fft / (chirp.sample_rate_hz * C)
    return n_fft, kappa, chirp.ref_freq_hz / C, s / (2 * C * C), s / (C * C)


def _tables(z: np.ndarray, n_fft: int, max_bin: float, z1: np.ndarray | None = None,
            kappa: float = 1.0) -> np.ndarray:
    """Band-centred range profiles ``P(k) = e^{+j 2 pi n_c k / N} FFT_N(z)[k mod N]`` for k = -OFF...

    Returned as float64 rows of interleaved (re, im) pairs, ``tab[i, 2 (k + OFF) + {0, 1}]``: a Keys
    look-up then reads its 4 taps from one 64-byte stretch, and LLVM pairs the real and imaginary
    loads and multiply-adds into 2-wide vector operations (measured 13-25 % faster for the
    single-bounce kernel than separate float32 re and im tables).  The FFT runs in complex64 (its
    round-off, ~1e-7 of the peak, is far below the interpolation error) on one thread, one call
    for all rows; the band-centring phasor (and the fold below) is one parallel numba pass.

    With ``z1`` (a first-order coupling profile for every row of ``z``) the table is
    ``P0(k) + (k / kappa) P1(k)``.  The multi-bounce kernels need ``P0(m) + B P1(m)`` at the
    fractional bin ``m = kappa B`` of the variable path length ``B``.  Because ``B = m / kappa``
    exactly, the coupling can be folded into the table at the integer bins before the look-up:
    the Keys interpolation of the folded table differs from ``Keys(P0)(m) + B Lin(P1)(m)`` only
    by the interpolation error of the coupling profile, itself ~1e-3 of ``P0`` (a few 1e-7 of the
    peak), and it halves the table reads.
    """
    w = z.shape[-1]
    rows = np.asarray(z, np.complex64).reshape(-1, w)
    n_rows = rows.shape[0]
    if z1 is not None:
        rows = np.concatenate([rows, np.asarray(z1, np.complex64).reshape(-1, w)])
    spec = scipy.fft.fft(rows, n=n_fft, axis=-1, workers=1)
    k = np.arange(-_OFF, int(math.ceil(max_bin)) + 4)
    ph = np.exp(2j * np.pi * ((w - 1) / 2) * k / n_fft)
    tab = np.empty((n_rows, 2 * k.size))
    _centre(spec, k % n_fft, ph.real.copy(), ph.imag.copy(), k / kappa, z1 is not None, tab)
    return tab


@nb.njit(parallel=True, cache=True, fastmath=True)
def _centre(spec, kk, phr, phi, blen, fold, tab):
    """``tab[i]`` = centred ``spec[i]`` (+ ``blen`` x centred ``spec[n + i]`` with ``fold``), interleaved."""
    n = tab.shape[0]
    for i in nb.prange(n):
        for j in range(kk.size):
            v = spec[i, kk[j]]
            re = v.real * phr[j] - v.imag * phi[j]
            im = v.real * phi[j] + v.imag * phr[j]
            if fold:
                u = spec[n + i, kk[j]]
                re += blen[j] * (u.real * phr[j] - u.imag * phi[j])
                im += blen[j] * (u.real * phi[j] + u.imag * phr[j])
            tab[i, 2 * j] = re
            tab[i, 2 * j + 1] = im


@nb.njit(cache=True, fastmath=True)
def _psi_fast(lengths, a1, a2, dn, n_w):
    """``exp(-j 2 pi (a1 L - a2 L^2 + n dn L))`` for every length (flat) and n < n_w (polynomial sincos)."""
    out = np.empty((lengths.size, n_w), np.complex128)
    for i in range(lengths.size):
        length = lengths[i]
        a = a1 * length - a2 * length * length
        a -= np.floor(a)
        d = dn * length
        for n in range(n_w):
            c, s = _cis(-(a + n * d))
            out[i, n] = complex(c, s)
    return out


def _psi(lengths: np.ndarray, chirp: Chirp) -> np.ndarray:
    """``exp(-j 2 pi (f_n L / c - S L^2 / (2 c^2)))`` for lengths (...,) -> (..., W).

    Equal to ``conj(fmcw_model(L, ...))`` up to the ~3e-8 error of the polynomial sincos (only the
    fast kernels' pre-filters use it; numpy's complex ``exp`` of these large phases cost more than
    the triple-bounce kernel itself).
    """
    lengths = np.asarray(lengths, float)
    s = chirp.slope_hz_per_s
    out = _psi_fast(np.ascontiguousarray(lengths.reshape(-1)), chirp.first_freq_hz / C, s / (2 * C * C),
                    s / (C * chirp.sample_rate_hz), chirp.n_sample)
    return out.reshape(*lengths.shape, chirp.n_sample)


def _radius(*arrays: np.ndarray) -> float:
    """Largest distance (m) from the reference point of any of the given (n, 2) point sets."""
    return max([math.sqrt(float(np.max(a[..., 0] ** 2 + a[..., 1] ** 2))) for a in arrays if np.size(a)] + [0.0])


def _exact_run(y, w_act, tx_act, elements, chirp, px, py, ta, ra, tx_mode, rx_mode, n_k) -> np.ndarray:
    out = np.zeros((n_k, px.size), np.complex128)
    cw = np.conj(w_act)
    _exact(
        np.ascontiguousarray(y.real, float), np.ascontiguousarray(y.imag, float), tx_act,
        np.ascontiguousarray(cw.real), np.ascontiguousarray(cw.imag), np.asarray(elements.rx_pos, float),
        px, py, ta, ra, tx_mode, rx_mode, chirp.first_freq_hz / C, chirp.slope_hz_per_s / C**2,
        chirp.slope_hz_per_s / (C * chirp.sample_rate_hz), 1.0 / chirp.n_sample, out,
    )
    return out


# ----------------------------------------------------------------------------- public estimators


def single_bounce(y: np.ndarray, tx_weights: np.ndarray, elements: Elements, chirp: Chirp, points: np.ndarray,
                  *, method: Method = "fast", upsample: int = 8) -> np.ndarray:
    """Single-bounce adjoint inversion (Hydra eq. 4) at ``points``.

    Parameters
    ----------
    y : ndarray (rx, sample), complex
        IF vector of one TX configuration (see :mod:`radarflow.ops.range`).
    tx_weights : ndarray (tx,), complex
        That configuration's TX weights (SPEC section 1).
    elements, chirp : Elements, Chirp
        Element positions (local frame, m) and chirp parameters.
    points : ndarray (..., 2)
        Pixel positions ``p``, radar-local frame, m.
    method : {"fast", "exact"}
    upsample : int
        Range-FFT zero-padding factor of the fast kernel.

    Returns
    -------
    ndarray (...), complex128
        ``sigma_p`` with the SPEC section 1 normalisation ``1 / W``.

    Notes
    -----
    Eq. (4) with exact element distances.  The fast kernel factors the carrier
    per leg; the one dropped cross term, ``pi S (2 u_t u_r) / c^2`` with
    ``u = d - |p|`` the element offsets, is below 1e-5 rad for 10 cm apertures.

    Examples
    --------
    >>> el = Elements(np.zeros((1, 2)), np.zeros((1, 2)))
    >>> ch = Chirp(77e9, 60e12, 10e6, 5e-6, 64)
    >>> pts = np.array([[2.0, 0.0]])
    >>> y = fmcw_model(np.array([4.0]), ch.sample_times(), 77e9, 60e12)
    >>> abs(single_bounce(y, np.ones(1), el, ch, pts, method="exact"))
    array([1.])
    """
    y = np.asarray(y, complex)
    w = np.asarray(tx_weights, complex)
    _check(y, w, elements, chirp, method)
    tx_act, w_act = _active(w, elements)
    px, py, shape = _points(points)
    if method == "exact":
        dummy = np.zeros((1, 2))
        return _exact_run(y, w_act, tx_act, elements, chirp, px, py, dummy, dummy, 0, 0, 1)[0].reshape(shape)
    return single_bounce_beams(y[None], w[None], elements, chirp, points, upsample=upsample)[0]


def single_bounce_beams(ys: np.ndarray, tx_weights: np.ndarray, elements: Elements, chirp: Chirp,
                        points: np.ndarray, *, method: Method = "fast", upsample: int = 8) -> np.ndarray:
    """Eq. (4) for several TX configurations (beams) of one chirp at once.

    Parameters
    ----------
    ys : ndarray (beam, rx, sample), complex
        IF vectors, one per beam.
    tx_weights : ndarray (beam, tx), complex
        Each beam's TX weights.
    elements, chirp, points, method, upsample
        As :func:`single_bounce`.

    Returns
    -------
    ndarray (beam, ...), complex128
        ``single_bounce(ys[b], tx_weights[b], ...)`` for every beam ``b``.

    Notes
    -----
    The fast kernel computes the geometry (element distances, carrier
    phasors and interpolation weights, which depend on the pixel and the
    elements only) once for all beams and runs only the table look-ups per
    beam (:func:`single_bounce` is this with one beam).  TX elements inactive
    in some beams carry a zero weight there, which adds exact zeros: each
    beam's map equals its one-beam map.
    """
    ys = np.asarray(ys, complex)
    w = np.asarray(tx_weights, complex)
    if ys.ndim != 3 or w.ndim != 2 or len(ys) != len(w):
        raise ValueError(f"ys has shape {ys.shape!r} and tx_weights {w.shape!r}; expected (beam, rx, sample) "
                         "and (beam, tx) with the same number of beams")
    if method == "exact":
        return np.stack([single_bounce(ys[b], w[b], elements, chirp, points, method=method, upsample=upsample)
                         for b in range(len(ys))])
    for b in range(len(ys)):
        _check(ys[b], w[b], elements, chirp, method)
        _active(w[b], elements)
    act = np.any(np.abs(w) > 0, axis=0)
    tx_act = np.asarray(elements.tx_pos, float)[act]
    px, py, shape = _points(points)
    n_fft, kappa, fr, sq, _ = _constants(chirp, upsample)
    e, pm = _radius(elements.tx_pos, elements.rx_pos), _radius(np.stack([px, py], -1))
    # looked up at |p - tx| + |p - rx|
    tab = _tables(ys.reshape(-1, ys.shape[-1]), n_fft, kappa * 2 * (e + pm)).reshape(len(ys), ys.shape[1], -1)
    cw = np.conj(w[:, act])
    out = np.empty((len(ys), px.size), np.complex128)
    _single_fast_beams(tab, kappa, px, py, tx_act, np.ascontiguousarray(cw.real), np.ascontiguousarray(cw.imag),
                       np.asarray(elements.rx_pos, float), fr, sq, 1.0 / chirp.n_sample, out)
    return out.reshape(len(ys), *shape)


def _anchor_prefilter(w_act: np.ndarray, tx_act: np.ndarray, anchors: np.ndarray, chirp: Chirp):
    """Per TX-side anchor: ``U[k, t, n] = conj(w_t) psi(|tx_t - a_k|)``, offsets ``delta`` and mean length."""
    a_t = _dist(tx_act[None, :, :], anchors[:, None, :])  # (K, T)
    abar = a_t.mean(axis=1)
    u = np.conj(w_act)[None, :, None] * _psi(a_t, chirp)  # (K, T, W)
    return u, a_t - abar[:, None], abar


def double_bounce(y: np.ndarray, tx_weights: np.ndarray, elements: Elements, chirp: Chirp, points: np.ndarray,
                  anchors: np.ndarray, *, method: Method = "fast", upsample: int = 8,
                  average: bool = False) -> np.ndarray:
    """Double-bounce adjoint inversion (Hydra eq. 9): path ``tx -> a_k -> p' -> rx``.

    Parameters
    ----------
    y, tx_weights, elements, chirp, method, upsample
        As :func:`single_bounce`.
    points : ndarray (..., 2)
        Candidate locations ``p'`` (local frame, m).
    anchors : ndarray (K, 2)
        Single-bounce detections ``p`` in S1 (local frame, m).
    average : bool
        Return the paper's averaged magnitude ``(1/|S1|) sum_p |sigma_{p;p'}|``
        (shape (...), float64) instead of every complex map (K, ...).

    Notes
    -----
    Eq. (9).  The fast kernel folds ``conj(w_t) model(|tx_t - a|)`` into the
    profiles (exact in the element distances) and treats the chirp-term
    coupling ``S (A_t - A_mean) B / c^2`` to first order and the receive
    array's ``S (A + b) (c_r - |p'|) / c^2`` to second order.
    """
    y = np.asarray(y, complex)
    w = np.asarray(tx_weights, complex)
    _check(y, w, elements, chirp, method)
    tx_act, w_act = _active(w, elements)
    px, py, shape = _points(points)
    anchors = np.asarray(anchors, float).reshape(-1, 2)
    n_k = len(anchors)
    if n_k == 0:
        return np.zeros(shape) if average else np.zeros((0, *shape), complex)
    if method == "exact":
        maps = _exact_run(y, w_act, tx_act, elements, chirp, px, py, anchors, anchors, 1, 0, n_k)
        return np.abs(maps).mean(0).reshape(shape) if average else maps.reshape(n_k, *shape)
    n_fft, kappa, fr, sq, sc2 = _constants(chirp, upsample)
    u, delta, abar = _anchor_prefilter(w_act, tx_act, anchors, chirp)
    g0 = u.sum(axis=1)  # (K, W)
    g1 = (u * (2j * np.pi * sc2 * delta)[:, :, None]).sum(axis=1)
    pm, am, e = _radius(np.stack([px, py], -1)), _radius(anchors), _radius(elements.rx_pos)
    reach = kappa * (2 * pm + am + e)  # looked up at |a - p'| + |p' - rx|
    tab = _tables(g0[:, None, :] * y[None], n_fft, reach, g1[:, None, :] * y[None], kappa)
    out_c = np.empty((n_k, px.size) if not average else (0, 0), np.complex128)
    out_abs = np.empty(px.size)
    _double_fast(tab, kappa, px, py, anchors, abar, np.asarray(elements.rx_pos, float),
                 fr, sq, sc2, 1.0 / chirp.n_sample, not average, out_c, out_abs)
    return out_abs.reshape(shape) if average else out_c.reshape(n_k, *shape)


@nb.njit(parallel=True, cache=True, fastmath=True)
def _pair_filters(u_d, delta, m, v_d, eps, ia, ib, c2):
    """Per anchor pair k = (a, b) (eq. 10's fixed legs): with ``q0[t] = sum_r M[t, r] V[b, r]`` and
    ``q1[t] = sum_r M[t, r] V[b, r] eps[k, r]``, returns ``z0 = sum_t U[a, t] q0[t]`` and
    ``z1 = j c2 sum_t U[a, t] (delta[k, t] q0[t] + q1[t])``, each (K, W).

    A loop instead of numpy's batched matmul (9 x 16 x 256 products per pair): in complex128 that
    took 2-8 ms here, and in complex64 it went through OpenBLAS, whose worker threads then spun
    and took the cores from the imaging kernel that follows.
    """
    n_k, n_t, n_r = m.shape
    n_w = v_d.shape[-1]
    z0 = np.zeros((n_k, n_w), np.complex128)
    z1 = np.zeros((n_k, n_w), np.complex128)
    for k in nb.prange(n_k):
        q0 = np.empty(n_w, np.complex128)
        q1 = np.empty(n_w, np.complex128)
        a, b = ia[k], ib[k]
        for t in range(n_t):
            q0[:] = 0
            q1[:] = 0
            for r in range(n_r):
                c = m[k, t, r]
                ce = c * eps[k, r]
                for w in range(n_w):
                    vv = v_d[b, r, w]
                    q0[w] += c * vv
                    q1[w] += ce * vv
            dl = delta[k, t]
            for w in range(n_w):
                uu = u_d[a, t, w]
                z0[k, w] += uu * q0[w]
                z1[k, w] += uu * (dl * q0[w] + q1[w])
        for w in range(n_w):
            z1[k, w] *= 1j * c2
    return z0, z1


def triple_bounce(y: np.ndarray, tx_weights: np.ndarray, elements: Elements, chirp: Chirp, points: np.ndarray,
                  pairs: np.ndarray, *, method: Method = "fast", upsample: int = 8,
                  average: bool = False) -> np.ndarray:
    """Triple-bounce adjoint inversion (Hydra eq. 10): path ``tx -> a_k -> p'' -> b_k -> rx``.

    Parameters
    ----------
    points : ndarray (..., 2)
        Candidate locations ``p''`` (local frame, m), anywhere (also behind the radar).
    pairs : ndarray (K, 2, 2)
        Anchor pairs ``(p, p')``: ``pairs[k, 0]`` the TX-side anchor (in S1),
        ``pairs[k, 1]`` the RX-side anchor (local frame, m).
    average : bool
        Return ``(1/K) sum_k |sigma_{p;p'';p'}|`` instead of every complex map.

    Notes
    -----
    Eq. (10).  The fast kernel folds both fixed legs, summed over every
    (t, r), into one profile per anchor pair; the chirp-term coupling
    ``S (E_tr - E_mean) b / c^2`` is kept to first order (folded into that
    profile, see :func:`_tables`).
    """
    y = np.asarray(y, complex)
    w = np.asarray(tx_weights, complex)
    _check(y, w, elements, chirp, method)
    tx_act, w_act = _active(w, elements)
    px, py, shape = _points(points)
    pairs = np.asarray(pairs, float).reshape(-1, 2, 2)
    n_k = len(pairs)
    if n_k == 0:
        return np.zeros(shape) if average else np.zeros((0, *shape), complex)
    pa, pb = np.ascontiguousarray(pairs[:, 0]), np.ascontiguousarray(pairs[:, 1])
    if method == "exact":
        maps = _exact_run(y, w_act, tx_act, elements, chirp, px, py, pa, pb, 1, 1, n_k)
        return np.abs(maps).mean(0).reshape(shape) if average else maps.reshape(n_k, *shape)
    n_fft, kappa, fr, sq, sc2 = _constants(chirp, upsample)
    rx = np.asarray(elements.rx_pos, float)
    # the pre-filters depend on one anchor each: computed per distinct anchor (|S1|, |S2| of them), not per pair
    ua, inv_a = np.unique(pa, axis=0, return_inverse=True)
    ub, inv_b = np.unique(pb, axis=0, return_inverse=True)
    inv_a, inv_b = inv_a.reshape(-1), inv_b.reshape(-1)
    u_d, delta_d, abar_d = _anchor_prefilter(w_act, tx_act, ua, chirp)  # (A, T, W)
    delta, abar = delta_d[inv_a], abar_d[inv_a]
    d_rd = _dist(rx[None, :, :], ub[:, None, :])  # (B, R)
    d_r = d_rd[inv_b]  # (K, R)
    dbar = d_r.mean(axis=1)
    v_d = y[None] * _psi(d_rd, chirp)  # (B, R, W)
    # cross term of the chirp term between the fixed legs: exp(+j 2 pi S A_t D_r / c^2), exact
    m = np.exp(2j * np.pi * sc2 * _dist(tx_act[None, :, :], pa[:, None, :])[:, :, None] * d_r[:, None, :])
    z0, z1 = _pair_filters(u_d, delta, m, v_d, d_r - dbar[:, None], inv_a.astype(np.int64), inv_b.astype(np.int64),
                           2 * np.pi * sc2)
    ebar = abar + dbar
    reach = kappa * 2 * (_radius(np.stack([px, py], -1)) + _radius(pa, pb))  # at |a - p''| + |p'' - b|
    tab = _tables(z0, n_fft, reach, z1, kappa)
    out_c = np.empty((n_k, px.size) if not average else (0, 0), np.complex128)
    out_abs = np.empty(px.size)
    upos, inv = np.unique(np.concatenate([pa, pb]), axis=0, return_inverse=True)
    inv = inv.reshape(-1).astype(np.int64)
    _triple_fast(tab, kappa, px, py, np.ascontiguousarray(upos), inv[:n_k].copy(), inv[n_k:].copy(),
                 ebar, fr, sq, sc2, 1.0 / chirp.n_sample, not average, out_c, out_abs)
    return out_abs.reshape(shape) if average else out_c.reshape(n_k, *shape)
