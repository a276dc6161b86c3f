"""FMCW forward model: multi-bounce path tracing and the SPEC section 1 IF signal.

Physics, not imaging run backwards.  A capture is simulated in three steps:

1. :func:`trace_paths` enumerates propagation paths ``TX -> s1 -> ... -> sk ->
   RX`` (``k = 0`` is the direct path between two radars, ``k <= 3``) through
   the scatterers of a :class:`~radarflow.ops.scene.SceneArrays`, with an
   occlusion test on every leg, spreading loss per leg, material
   reflectivities and antenna element patterns, and prunes them (rule below).
2. :func:`channel_response` evaluates, for every TX element ``t`` and RX element
   ``r``, the exact per-element path length ``L = |tx_t - s1| + (inner legs) +
   |sk - rx_r|`` and the IF model ``a exp(+j 2 pi (f0 tau + S tau (t_n + delta)
   - S tau^2 / 2))`` (SPEC section 1: residual video phase, ADC start time in
   ``t_n = t_adc + n / fs``, ``delta`` the receiver's ramp lag for bistatic
   channels).  ``method="fast"`` splits the phase into path, TX-element and
   RX-element factors (numba, phase recurrences) and sums their products
   (see :func:`_channel_fast`, relative error < 1e-4); ``method="exact"`` sums
   the formula directly in numpy.
3. :func:`simulate_radar` (one radar, TX weights per configuration: TDM MIMO
   or TX beamforming) and :func:`simulate_multistatic` (radars with separate
   clocks, MulDar slots) add the per-chirp clock offsets, the one-sided IF
   passband :func:`if_response`, thermal noise at a set SNR, and return complex
   ADC counts (the raw-format writers round and clip them to int16).

Amplitude scale
---------------
Path amplitudes follow the radar equation per leg (see
:mod:`radarflow.ops.scene`) and are converted to ADC counts with one system
gain: a point target of RCS 1 m^2 at 1 m on boresight of a monostatic radar
gives ``ref_counts`` (default 1000) counts per sample before the IF filter.
``snr_db`` sets the complex noise RMS to ``ref_counts * 10^(-snr_db / 20)``
(default 50 dB: about 3 counts, a realistic few-LSB floor; the int16 full
scale of 32767 counts is reached only by very strong direct paths).

Pruning rule (documented, deterministic)
----------------------------------------
* Order 1: every scatterer.  Order 2: every ordered pair ``i != j``.
* Order 3: for each middle scatterer ``j`` only the ``prefixes_per_mid``
  (default 24) strongest prefixes ``TX -> i -> j`` are extended, ranked by
  ``|g_tx rho_i(TX, j)| / (d_Ti d_ij) * rho_max(j)``, and only when an upper
  bound of the completed path (the best continuation ``j -> k -> RX`` with
  ``rho_max``) can reach the floor; every ``k != j`` is then tried.
* A path of any order is kept only when its amplitude is at least
  ``rel_floor`` (default 1e-3, -60 dB, about the dynamic range of the TI
  front ends) times the strongest single-bounce amplitude and at least
  ``abs_floor`` (the simulators pass 20 dB below the noise after full
  coherent integration); per order at most ``max_paths`` (default 8000)
  strongest paths are kept.
* Occlusion of inner legs uses the scatterers' nominal positions (facet
  centres, circle centres), of outer legs the glint points.

Notes
-----
Interpretations written down:

* Elevation is not modelled (2-D scene; the cascade's elevated TX1..TX3 are
  not used by the scenarios).  Element patterns are ``max(cos theta, 0)^q``
  in amplitude (``q = 1``) with a -26 dB floor behind the board.
* On-board TX->RX coupling of a monostatic radar is not simulated (its beat is
  a few kHz, suppressed by the HPF).
* IF filter: magnitude only (no phase response), evaluated at each path's
  reference beat frequency: first-order high-pass sections (``hpf_hz``, the
  AWR2243 HPF1/HPF2 corners 175 kHz / 350 kHz), a 4th-order Butterworth
  low-pass at ``0.9 fs`` and ``image_rejection_db`` (30 dB) for negative
  beats, complex1x being one-sided.  Beats at or beyond ``fs`` alias, as
  sampling makes them.
* Bistatic clocks (SPEC section 1): per ordered pair a fixed trigger delay
  ``delta0`` and carrier offset ``cfo``, per chirp a jitter ``eps`` (Gaussian,
  ``jitter_s``) and a uniform LO phase ``phi``.  ``delta0`` is drawn so that
  the direct path's beat lands uniformly in ``[0.3, 0.6] fs`` given the
  receive start-frequency offsets (what MulDar's coarse offsets achieve).
  The per-chirp residual ``exp(j 2 pi S eps tau)`` is applied at the direct
  path's delay (its spread ``2 pi S eps (tau - tau_d)`` is below 0.01 rad for
  ``eps <= 1 ns``, the default jitter, over 10 m of excess path, and at most
  0.03 rad at the clipped 3-sigma tail); ``method="exact"`` evaluates it for
  every path.
* Breathing / sway (``motion`` of :func:`simulate_radar`): the radius of a
  person's circle changes per frame; paths through the person are re-evaluated
  frame by frame, the rest of the scene is static.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numba
import numpy as np

from radarflow.ops.scene import SceneArrays, leg_transmission, scatter, scatter_point
from radarflow.schemas.conventions import C, centre_frequency_hz, element_table, local_to_global

Method = Literal["fast", "exact"]
METHODS = ("fast", "exact")


@dataclass(frozen=True)
class FmcwChirp:
    """Profile parameters (SI units).  ``start_freq_hz`` is the transmitter's nominal start frequency."""

    start_freq_hz: float
    slope_hz_per_s: float
    sample_rate_hz: float
    n_samples: int
    adc_start_s: float
    idle_s: float
    ramp_end_s: float
    frame_period_s: float = 0.1
    hpf_hz: tuple[float, ...] = (175e3, 350e3)
    lpf_fraction: float = 0.9
    image_rejection_db: float = 30.0

    def __post_init__(self):
        end = self.adc_start_s + self.n_samples / self.sample_rate_hz
        if end > self.ramp_end_s * (1 + 1e-9):
            raise ValueError(
                f"chirp samples end at {end * 1e6:.2f} us, after the ramp end {self.ramp_end_s * 1e6:.2f} us; "
                f"lower n_samples or raise ramp_end_s"
            )

    @property
    def sample_times(self) -> np.ndarray:
        """``t_n = t_adc + n / fs`` (s), (n_samples,)."""
        return self.adc_start_s + np.arange(self.n_samples) / self.sample_rate_hz

    @property
    def centre_freq_hz(self) -> float:
        return centre_frequency_hz(self.start_freq_hz, self.slope_hz_per_s, self.adc_start_s, self.n_samples,
                                   self.sample_rate_hz)

    @property
    def wavelength_m(self) -> float:
        return C / self.centre_freq_hz


@dataclass(frozen=True)
class RadarPose:
    """A radar of ``model`` at pose ``(x, y, yaw_deg)`` (SPEC section 1)."""

    model: str
    x: float = 0.0
    y: float = 0.0
    yaw_deg: float = 90.0
    mirror_azimuth: bool = False

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y], float)

    def elements(self) -> tuple[np.ndarray, np.ndarray]:
        """TX and RX element positions in the global frame, (n_tx, 2) and (n_rx, 2), m."""
        t = element_table(self.model, mirror_azimuth=self.mirror_azimuth)
        return (local_to_global(t.tx_pos, self.xy, self.yaw_deg), local_to_global(t.rx_pos, self.xy, self.yaw_deg))

    def azimuth_deg(self, xy: np.ndarray) -> np.ndarray:
        """Local azimuth (deg, positive left) of global points ``(..., 2)``."""
        d = np.asarray(xy, float) - self.xy
        ang = np.arctan2(d[..., 1], d[..., 0]) - np.deg2rad(self.yaw_deg)
        return np.rad2deg(np.angle(np.exp(1j * ang)))


def element_gain(theta_rad: np.ndarray, *, q: float = 1.0, floor: float = 0.05) -> np.ndarray:
    """Amplitude element pattern ``floor + (1 - floor) max(cos theta, 0)^q`` (theta from boresight)."""
    return floor + (1 - floor) * np.maximum(np.cos(theta_rad), 0.0) ** q


@dataclass
class Paths:
    """Propagation paths of one (TX radar, RX radar) pair.

    ``first``/``last`` (P, 2) the first and last scattering points (global m),
    ``mid`` (P,) the length of the inner legs plus slab excess (m), ``direct``
    (P,) True for the direct TX->RX path (``first``/``last`` unused),
    ``amp`` (P,) complex amplitude (radar-equation units, before the system
    gain and the IF filter), ``order`` (P,) the number of bounces,
    ``ids`` (P, 3) scatterer indices (-1 unused).
    """

    first: np.ndarray
    last: np.ndarray
    mid: np.ndarray
    direct: np.ndarray
    amp: np.ndarray
    order: np.ndarray
    ids: np.ndarray
    stats: dict = field(default_factory=dict)

    @staticmethod
    def concat(parts: list[Paths]) -> Paths:
        return Paths(*(np.concatenate([getattr(p, k) for p in parts]) for k in
                       ("first", "last", "mid", "direct", "amp", "order", "ids")),
                     stats={k: v for p in parts for k, v in p.stats.items()})

    def select(self, keep: np.ndarray) -> Paths:
        return Paths(self.first[keep], self.last[keep], self.mid[keep], self.direct[keep], self.amp[keep],
                     self.order[keep], self.ids[keep], dict(self.stats))

    def __len__(self) -> int:
        return len(self.amp)

    def ref_length(self, tx_ref: np.ndarray, rx_ref: np.ndarray) -> np.ndarray:
        """Path length between the two reference points (m), (P,)."""
        lo = np.linalg.norm(self.first - tx_ref, axis=-1) + self.mid + np.linalg.norm(self.last - rx_ref, axis=-1)
        return np.where(self.direct, np.linalg.norm(np.asarray(tx_ref) - np.asarray(rx_ref)) + self.mid, lo)


def _local_theta(pose: RadarPose, pts: np.ndarray) -> np.ndarray:
    return np.deg2rad(pose.azimuth_deg(pts))


def _chunks(n: int, size: int):
    for s in range(0, n, size):
        yield slice(s, min(s + size, n))


def trace_paths(
    sa: SceneArrays,
    tx: RadarPose,
    rx: RadarPose,
    *,
    wavelength: float,
    max_order: int = 3,
    direct: bool | None = None,
    rel_floor: float = 1e-3,
    abs_floor: float = 0.0,
    max_paths: int = 8_000,
    prefixes_per_mid: int = 24,
    pattern_q: float = 1.0,
    method: Method = "fast",
) -> Paths:
    """Enumerate and prune propagation paths from radar ``tx`` to radar ``rx`` (see module Notes).

    Parameters
    ----------
    sa : SceneArrays
        The scene (:func:`radarflow.ops.scene.build_arrays`).
    tx, rx : RadarPose
        Transmitting and receiving radar (the same object for monostatic).
    wavelength : float
        Wavelength (m) used for reflectivities (the sampled band's centre).
    max_order : int
        Highest number of bounces (0..3).
    direct : bool, optional
        Include the direct TX->RX path (default: when the radars differ).
    rel_floor, abs_floor, max_paths, prefixes_per_mid :
        Pruning (module Notes).
    method : {"fast", "exact"}
        Third-order amplitudes in numba, or the numpy formulas of
        :func:`radarflow.ops.scene.scatter` (the same paths result).

    Returns
    -------
    Paths
        Amplitudes in radar-equation units ``(lambda / 4 pi) prod(rho) / prod(d)``.

    Notes
    -----
    Hydra eqs. (2), (7), (8) (single-, double-, triple-bounce paths) with
    diffuse *and* specular scatterers; MULDAR section 6.1 for the bistatic
    ellipse geometry.
    """
    if not 0 <= max_order <= 3:
        raise ValueError(f"max_order = {max_order!r}; valid: 0, 1, 2, 3")
    tref, rref = tx.xy, rx.xy
    same = np.allclose(tref, rref) and tx.yaw_deg == rx.yaw_deg
    direct = (not same) if direct is None else direct
    k4 = wavelength / (4 * np.pi)
    parts: list[Paths] = []
    e2 = np.zeros((0, 2))
    if direct:
        amp, extra = leg_transmission(sa, tref[None], rref[None])
        g = element_gain(_local_theta(tx, rref[None]), q=pattern_q) * element_gain(_local_theta(rx, tref[None]), q=pattern_q)
        dd = float(np.linalg.norm(tref - rref))
        parts.append(Paths(np.zeros((1, 2)), np.zeros((1, 2)), extra, np.array([True]),
                           (k4 * g * amp / dd).astype(complex), np.array([0]), np.full((1, 3), -1)))
    n = sa.n
    if max_order == 0 or n == 0:
        return Paths.concat(parts) if parts else Paths(e2, e2, np.zeros(0), np.zeros(0, bool), np.zeros(0, complex),
                                                      np.zeros(0, int), np.zeros((0, 3), int))
    idx = np.arange(n)
    T = np.tile(tref, (n, 1))
    R = np.tile(rref, (n, 1))
    # -- order 1 ---------------------------------------------------------------
    p1 = scatter_point(sa, idx, T, R)
    rho1 = scatter(sa, idx, T, R, wavelength)
    vt, et = leg_transmission(sa, T, p1, skip_seg_b=sa.seg, skip_circ_b=sa.circ)
    vr, er = leg_transmission(sa, p1, R, skip_seg_a=sa.seg, skip_circ_a=sa.circ)
    dt = np.linalg.norm(p1 - tref, axis=-1)
    dr = np.linalg.norm(p1 - rref, axis=-1)
    gt = element_gain(_local_theta(tx, sa.pos), q=pattern_q)
    gr = element_gain(_local_theta(rx, sa.pos), q=pattern_q)
    a1 = k4 * gt * gr * rho1 * vt * vr / (dt * dr)
    ref = float(np.max(np.abs(a1))) if n else 0.0
    floor = max(rel_floor * ref, abs_floor)
    parts.append(_keep(Paths(p1, p1, et + er, np.zeros(n, bool), a1, np.ones(n, int),
                             np.stack([idx, -np.ones(n, int), -np.ones(n, int)], -1)), floor, max_paths))
    if max_order >= 2 and n > 1:
        # pairwise visibility and lengths between nominal positions
        vis, ext = _pair_visibility(sa)
        dist = np.linalg.norm(sa.pos[:, None] - sa.pos[None], axis=-1)
        np.fill_diagonal(dist, np.inf)
        ii, jj = np.nonzero(vis > 0)
        p2 = _order2(sa, ii, jj, tref, rref, wavelength, vt, et, vr, er, gt, gr, vis, ext, k4)
        parts.append(_keep(p2, floor, max_paths))
        if max_order >= 3:
            rmax = sa.rho_max(wavelength)
            pre = np.zeros((n, n))
            rho_i = scatter(sa, ii, tref[None].repeat(len(ii), 0), sa.pos[jj], wavelength)
            pre[ii, jj] = np.abs(gt[ii] * rho_i * vt[ii] * vis[ii, jj]) / (dt[ii] * dist[ii, jj]) * rmax[jj]
            # best possible continuation j -> k -> RX, bounding the full amplitude of a prefix
            cont = rmax[None] * gr[None] * vis * vr[None] / (np.where(np.isfinite(dist), dist, 1.0) * dr[None])
            bound = k4 * pre * np.max(np.where(np.eye(n, dtype=bool), 0.0, cont), axis=1)[None]
            k = min(prefixes_per_mid, n - 1)
            top = np.argpartition(-pre, k - 1, axis=0)[:k]  # (k, n): best i per column j
            pi = top.ravel()
            pj = np.tile(np.arange(n), k)
            ok = (pre[pi, pj] > 0) & (bound[pi, pj] >= floor)
            pi, pj = pi[ok], pj[ok]
            parts.append(_keep(_order3(sa, pi, pj, tref, rref, wavelength, vt, et, vr, er, gt, gr, vis, ext, k4,
                                       floor, max_paths, method), floor, max_paths))
    out = Paths.concat(parts)
    out.stats.update({f"order{o}": int(np.sum(out.order == o)) for o in range(max_order + 1)})
    return out


def _keep(p: Paths, floor: float, max_paths: int) -> Paths:
    mag = np.abs(p.amp)
    keep = np.nonzero(mag >= floor)[0] if floor > 0 else np.nonzero(mag > 0)[0]
    if len(keep) > max_paths:
        keep = keep[np.argsort(-mag[keep], kind="stable")[:max_paths]]
        keep.sort()
    return p.select(keep)


def _pair_visibility(sa: SceneArrays) -> tuple[np.ndarray, np.ndarray]:
    n = sa.n
    vis = np.zeros((n, n))
    ext = np.zeros((n, n))
    iu, ju = np.triu_indices(n, 1)
    for s in _chunks(len(iu), 20_000):
        i, j = iu[s], ju[s]
        amp, extra = leg_transmission(sa, sa.pos[i], sa.pos[j], skip_seg_a=sa.seg[i], skip_seg_b=sa.seg[j],
                                      skip_circ_a=sa.circ[i], skip_circ_b=sa.circ[j])
        vis[i, j] = vis[j, i] = amp
        ext[i, j] = ext[j, i] = extra
    return vis, ext


def _order2(sa, ii, jj, tref, rref, lam, vt, et, vr, er, gt, gr, vis, ext, k4) -> Paths:
    firsts, lasts, mids, amps, idss = [], [], [], [], []
    for s in _chunks(len(ii), 50_000):
        i, j = ii[s], jj[s]
        m = len(i)
        T = np.tile(tref, (m, 1))
        R = np.tile(rref, (m, 1))
        pi = scatter_point(sa, i, T, sa.pos[j])
        pj = scatter_point(sa, j, sa.pos[i], R)
        rho = scatter(sa, i, T, sa.pos[j], lam) * scatter(sa, j, sa.pos[i], R, lam)
        d = np.linalg.norm(pi - tref, axis=-1) * np.linalg.norm(pj - pi, axis=-1) * np.linalg.norm(pj - rref, axis=-1)
        amps.append(k4 * gt[i] * gr[j] * rho * vt[i] * vis[i, j] * vr[j] / d)
        firsts.append(pi)
        lasts.append(pj)
        mids.append(np.linalg.norm(pj - pi, axis=-1) + et[i] + ext[i, j] + er[j])
        idss.append(np.stack([i, j, -np.ones(m, int)], -1))
    m = len(ii)
    return Paths(np.concatenate(firsts), np.concatenate(lasts), np.concatenate(mids), np.zeros(m, bool),
                 np.concatenate(amps), np.full(m, 2), np.concatenate(idss))


@numba.njit(cache=True)
def _rho_nb(i, sx, sy, dx, dy, lam, pos, is_facet, normal, tangent, length, height, radius, gamma, diffuse, psi):
    """Scalar twin of :func:`radarflow.ops.scene.scatter` (same formulas); returns (re, im, px, py)."""
    cx, cy = pos[i, 0], pos[i, 1]
    if is_facet[i]:
        px, py = cx, cy
    else:
        ax, ay = sx - cx, sy - cy
        na = max(math.hypot(ax, ay), 1e-12)
        bx, by = dx - cx, dy - cy
        nb = max(math.hypot(bx, by), 1e-12)
        ux, uy = ax / na + bx / nb, ay / na + by / nb
        nu = max(math.hypot(ux, uy), 1e-12)
        px, py = cx + radius[i] * ux / nu, cy + radius[i] * uy / nu
    ix, iy = sx - px, sy - py
    di = math.hypot(ix, iy)
    ox, oy = dx - px, dy - py
    do = math.hypot(ox, oy)
    ix, iy = ix / max(di, 1e-12), iy / max(di, 1e-12)
    ox, oy = ox / max(do, 1e-12), oy / max(do, 1e-12)
    h = height[i]
    h_eff = min(h, math.sqrt(lam * di * do / max(di + do, 1e-12)))
    cp, sp = math.cos(psi[i]), math.sin(psi[i])
    if is_facet[i]:
        ci = normal[i, 0] * ix + normal[i, 1] * iy
        co = normal[i, 0] * ox + normal[i, 1] * oy
        if ci * co <= 0:
            return 0.0, 0.0, px, py
        ci, co = abs(ci), abs(co)
        ell = length[i]
        q = ((ix + ox) * tangent[i, 0] + (iy + oy) * tangent[i, 1]) * ell / lam
        sinc = 1.0 if q == 0.0 else math.sin(math.pi * q) / (math.pi * q)
        po = gamma[i] * (ell * h_eff / lam) * sinc * (ci + co) / 2
        dif = diffuse[i] * math.sqrt(ell * h) * math.sqrt(ci * co)
        return po + dif * cp, dif * sp, px, py
    a = radius[i]
    cos_half = min(max(math.hypot(ix + ox, iy + oy) / 2, 0.0), 1.0)
    g = gamma[i] * h_eff * math.sqrt(a * cos_half / (2 * lam))
    dif = diffuse[i] * math.sqrt(a * h)
    return g + dif * cp, dif * sp, px, py


@numba.njit(cache=True)
def _order3_nb(pi_, pj_, tx, ty, rx, ry, lam, k4, floor, pos, is_facet, normal, tangent, length, height, radius,
               gamma, diffuse, psi, vt, et, vr, er, gt, gr, vis, ext, o_ijk, o_amp, o_first, o_last, o_mid):
    n = pos.shape[0]
    cnt = 0
    for q in range(pi_.shape[0]):
        i, j = pi_[q], pj_[q]
        for k in range(n):
            if k == j or vis[j, k] <= 0 or vr[k] <= 0:
                continue
            a1r, a1i, pix, piy = _rho_nb(i, tx, ty, pos[j, 0], pos[j, 1], lam, pos, is_facet, normal, tangent,
                                         length, height, radius, gamma, diffuse, psi)
            a2r, a2i, pjx, pjy = _rho_nb(j, pos[i, 0], pos[i, 1], pos[k, 0], pos[k, 1], lam, pos, is_facet, normal,
                                         tangent, length, height, radius, gamma, diffuse, psi)
            a3r, a3i, pkx, pky = _rho_nb(k, pos[j, 0], pos[j, 1], rx, ry, lam, pos, is_facet, normal, tangent,
                                         length, height, radius, gamma, diffuse, psi)
            d12 = math.hypot(pjx - pix, pjy - piy)
            d23 = math.hypot(pkx - pjx, pky - pjy)
            d = math.hypot(pix - tx, piy - ty) * d12 * d23 * math.hypot(pkx - rx, pky - ry)
            s = k4 * gt[i] * gr[k] * vt[i] * vis[i, j] * vis[j, k] * vr[k] / d
            br = a1r * a2r - a1i * a2i
            bi = a1r * a2i + a1i * a2r
            cr = (br * a3r - bi * a3i) * s
            ci = (br * a3i + bi * a3r) * s
            if math.hypot(cr, ci) < floor or (cr == 0.0 and ci == 0.0):
                continue
            o_ijk[cnt, 0], o_ijk[cnt, 1], o_ijk[cnt, 2] = i, j, k
            o_amp[cnt, 0], o_amp[cnt, 1] = cr, ci
            o_first[cnt, 0], o_first[cnt, 1] = pix, piy
            o_last[cnt, 0], o_last[cnt, 1] = pkx, pky
            o_mid[cnt] = d12 + d23 + et[i] + ext[i, j] + ext[j, k] + er[k]
            cnt += 1
    return cnt


def _order3(sa, pi_, pj_, tref, rref, lam, vt, et, vr, er, gt, gr, vis, ext, k4, floor, max_paths,
            method: Method = "fast") -> Paths:
    n = sa.n
    out: list[Paths] = []
    step = max(1, 200_000 // n)
    for s in _chunks(len(pi_), step):
        if method == "fast":
            m = (s.stop - s.start) * n
            ijk = np.zeros((m, 3), np.int64)
            amp = np.zeros((m, 2))
            first = np.zeros((m, 2))
            last = np.zeros((m, 2))
            mid = np.zeros(m)
            cnt = _order3_nb(pi_[s].astype(np.int64), pj_[s].astype(np.int64), float(tref[0]), float(tref[1]),
                             float(rref[0]), float(rref[1]), float(lam), float(k4), float(floor), sa.pos,
                             sa.is_facet, sa.normal, sa.tangent, sa.length, sa.height, sa.radius, sa.gamma,
                             sa.diffuse, sa.psi, vt, et, vr, er, gt, gr, vis, ext, ijk, amp, first, last, mid)
            p = Paths(first[:cnt], last[:cnt], mid[:cnt], np.zeros(cnt, bool), amp[:cnt, 0] + 1j * amp[:cnt, 1],
                      np.full(cnt, 3), ijk[:cnt])
        else:
            p = _order3_numpy(sa, pi_[s], pj_[s], tref, rref, lam, vt, et, vr, er, gt, gr, vis, ext, k4)
        out.append(_keep(p, floor, max_paths))
    if not out:
        e2 = np.zeros((0, 2))
        return Paths(e2, e2, np.zeros(0), np.zeros(0, bool), np.zeros(0, complex), np.zeros(0, int), np.zeros((0, 3), int))
    return Paths.concat(out)


def _order3_numpy(sa, pi_, pj_, tref, rref, lam, vt, et, vr, er, gt, gr, vis, ext, k4) -> Paths:
    n = sa.n
    i = np.repeat(pi_, n)
    j = np.repeat(pj_, n)
    k = np.tile(np.arange(n), len(pi_))
    ok = (k != j) & (vis[j, k] > 0) & (vr[k] > 0)
    i, j, k = i[ok], j[ok], k[ok]
    m = len(i)
    T = np.tile(tref, (m, 1))
    R = np.tile(rref, (m, 1))
    p_i = scatter_point(sa, i, T, sa.pos[j])
    p_j = scatter_point(sa, j, sa.pos[i], sa.pos[k])
    p_k = scatter_point(sa, k, sa.pos[j], R)
    rho = (scatter(sa, i, T, sa.pos[j], lam) * scatter(sa, j, sa.pos[i], sa.pos[k], lam)
           * scatter(sa, k, sa.pos[j], R, lam))
    d12 = np.linalg.norm(p_j - p_i, axis=-1)
    d23 = np.linalg.norm(p_k - p_j, axis=-1)
    d = np.linalg.norm(p_i - tref, axis=-1) * d12 * d23 * np.linalg.norm(p_k - rref, axis=-1)
    amp = k4 * gt[i] * gr[k] * rho * vt[i] * vis[i, j] * vis[j, k] * vr[k] / d
    mid = d12 + d23 + et[i] + ext[i, j] + ext[j, k] + er[k]
    return Paths(p_i, p_k, mid, np.zeros(m, bool), amp, np.full(m, 3), np.stack([i, j, k], -1))


# -- IF filter --------------------------------------------------------------------------------------
def if_response(f_beat_hz: np.ndarray, chirp: FmcwChirp) -> np.ndarray:
    """Magnitude of the one-sided complex1x IF passband at beat frequencies ``f_beat_hz`` (see module Notes).

    Examples
    --------
    >>> ch = FmcwChirp(77e9, 79e12, 8e6, 256, 5e-6, 5e-6, 40e-6)
    >>> bool(if_response(np.array([2e6]), ch)[0] > 0.95), bool(if_response(np.array([-2e6]), ch)[0] < 0.05)
    (True, True)
    """
    f = np.asarray(f_beat_hz, float)
    af = np.abs(f)
    h = np.ones_like(af)
    for fc in chirp.hpf_hz:
        h = h * af / np.sqrt(af**2 + fc**2)
    fl = chirp.lpf_fraction * chirp.sample_rate_hz
    h = h / np.sqrt(1 + (af / fl) ** 8)
    return np.where(f < 0, h * 10 ** (-chirp.image_rejection_db / 20), h)


# -- channel response -------------------------------------------------------------------------------
@numba.njit(cache=True, parallel=True)
def _accumulate(tx, rx, first, last, mid, direct, amp_re, amp_im, f0, slope, t0, dt, n_samp, delta, out_re, out_im):
    n_tx, n_rx, n_p = tx.shape[0], rx.shape[0], first.shape[0]
    two_pi = 2.0 * math.pi
    c = 299_792_458.0
    for t in numba.prange(n_tx):
        for r in range(n_rx):
            for p in range(n_p):
                if direct[p]:
                    L = math.hypot(tx[t, 0] - rx[r, 0], tx[t, 1] - rx[r, 1]) + mid[p]
                else:
                    L = (math.hypot(tx[t, 0] - first[p, 0], tx[t, 1] - first[p, 1]) + mid[p]
                         + math.hypot(last[p, 0] - rx[r, 0], last[p, 1] - rx[r, 1]))
                tau = L / c
                ph0 = two_pi * (f0 * tau + slope * tau * (t0 + delta) - 0.5 * slope * tau * tau)
                ph0 = ph0 - two_pi * math.floor(ph0 / two_pi)
                dph = two_pi * slope * tau * dt
                zr, zi = math.cos(ph0), math.sin(ph0)
                wr, wi = math.cos(dph), math.sin(dph)
                ar, ai = amp_re[p], amp_im[p]
                vr = ar * zr - ai * zi
                vi = ar * zi + ai * zr
                for k in range(n_samp):
                    out_re[t, r, k] += vr
                    out_im[t, r, k] += vi
                    tmp = vr * wr - vi * wi
                    vi = vr * wi + vi * wr
                    vr = tmp


def channel_response(
    paths: Paths,
    tx_xy: np.ndarray,
    rx_xy: np.ndarray,
    chirp: FmcwChirp,
    *,
    amp: np.ndarray | None = None,
    f0_tx_hz: float | None = None,
    delta_s: float = 0.0,
    method: Method = "fast",
) -> np.ndarray:
    """Per-element IF signal of every path, summed: (n_tx, n_rx, n_samples) complex128.

    ``Z[t, r, n] = sum_p a_p exp(+j 2 pi (f0 tau + S tau (t_n + delta) - S tau^2 / 2))``
    with ``tau = L_p[t, r] / c`` from exact per-element path lengths (SPEC
    section 1; ``delta = 0`` gives the monostatic model ``f_n tau - S tau^2 / 2``).

    Parameters
    ----------
    paths : Paths
        From :func:`trace_paths`.
    tx_xy, rx_xy : ndarray (n_tx, 2), (n_rx, 2)
        Element positions, global frame, m.
    amp : ndarray (P,), optional
        Amplitudes to use instead of ``paths.amp`` (e.g. after the IF filter).
    f0_tx_hz : float, optional
        The transmitter's start frequency (default ``chirp.start_freq_hz``).
    delta_s : float
        Receiver ramp lag behind the transmitter (s), bistatic only.
    method : {"fast", "exact"}
        numba recurrence or direct numpy evaluation.

    Examples
    --------
    >>> p = Paths(np.array([[0.0, 3.0]]), np.array([[0.0, 3.0]]), np.zeros(1), np.zeros(1, bool),
    ...           np.ones(1, complex), np.ones(1, int), -np.ones((1, 3), int))
    >>> ch = FmcwChirp(77e9, 79e12, 8e6, 64, 5e-6, 5e-6, 40e-6)
    >>> z = channel_response(p, np.zeros((1, 2)), np.zeros((1, 2)), ch)
    >>> int(np.argmax(np.abs(np.fft.fft(z[0, 0]))))   # beat S * 6 m / c = 1.58 MHz -> bin 12.6
    13
    """
    if method not in METHODS:
        raise ValueError(f"method = {method!r}; valid: {', '.join(METHODS)}")
    f0 = chirp.start_freq_hz if f0_tx_hz is None else f0_tx_hz
    a = paths.amp if amp is None else np.asarray(amp)
    tx_xy = np.ascontiguousarray(tx_xy, float)
    rx_xy = np.ascontiguousarray(rx_xy, float)
    if method == "fast":
        return _channel_fast(paths, a, tx_xy, rx_xy, chirp, float(f0), float(delta_s))
    return _channel_exact(paths, a, tx_xy, rx_xy, chirp, f0, delta_s)


@numba.njit(cache=True)
def _gh(tx, rx, first, last, mid, amp_re, amp_im, f0, slope, t0, dt, delta, Gr, Gi, Hr, Hi):
    """Separable factors of the IF model per path (see :func:`_channel_fast`), (P, T, N) and (P, R, N)."""
    n_p, n_tx, n_samp = Gr.shape
    n_rx = Hr.shape[1]
    two_pi = 2.0 * math.pi
    c = 299_792_458.0
    g0r = np.empty(n_samp)
    g0i = np.empty(n_samp)
    for p in range(n_p):
        a0 = math.hypot(tx[0, 0] - first[p, 0], tx[0, 1] - first[p, 1])
        b0 = math.hypot(last[p, 0] - rx[0, 0], last[p, 1] - rx[0, 1])
        tau = (a0 + mid[p] + b0) / c
        ph = two_pi * (f0 * tau + slope * tau * (t0 + delta) - 0.5 * slope * tau * tau)
        ph -= two_pi * math.floor(ph / two_pi)
        dph = two_pi * slope * tau * dt
        vr = amp_re[p] * math.cos(ph) - amp_im[p] * math.sin(ph)
        vi = amp_re[p] * math.sin(ph) + amp_im[p] * math.cos(ph)
        wr, wi = math.cos(dph), math.sin(dph)
        for k in range(n_samp):
            g0r[k], g0i[k] = vr, vi
            tmp = vr * wr - vi * wi
            vi = vr * wi + vi * wr
            vr = tmp
        fk = f0 + slope * (t0 + delta) - slope * tau  # frequency that multiplies the element offsets
        for t in range(n_tx):
            al = math.hypot(tx[t, 0] - first[p, 0], tx[t, 1] - first[p, 1]) - a0
            ps = two_pi * (al / c * fk - 0.5 * slope * al * al / (c * c))
            ps -= two_pi * math.floor(ps / two_pi)
            dps = two_pi * al / c * slope * dt
            zr, zi = math.cos(ps), math.sin(ps)
            wr, wi = math.cos(dps), math.sin(dps)
            for k in range(n_samp):
                Gr[p, t, k] = g0r[k] * zr - g0i[k] * zi
                Gi[p, t, k] = g0r[k] * zi + g0i[k] * zr
                tmp = zr * wr - zi * wi
                zi = zr * wi + zi * wr
                zr = tmp
        for r in range(n_rx):
            be = math.hypot(last[p, 0] - rx[r, 0], last[p, 1] - rx[r, 1]) - b0
            ps = two_pi * (be / c * fk - 0.5 * slope * be * be / (c * c))
            ps -= two_pi * math.floor(ps / two_pi)
            dps = two_pi * be / c * slope * dt
            zr, zi = math.cos(ps), math.sin(ps)
            wr, wi = math.cos(dps), math.sin(dps)
            for k in range(n_samp):
                Hr[p, r, k] = zr
                Hi[p, r, k] = zi
                tmp = zr * wr - zi * wi
                zi = zr * wi + zi * wr
                zr = tmp


@numba.njit(cache=True, parallel=True, fastmath=True)
def _contract(Gr, Gi, Hr, Hi, out_re, out_im):
    """``out[t, r, n] += sum_p G[p, t, n] H[p, r, n]`` (complex, split re/im)."""
    n_p, n_tx, n_samp = Gr.shape
    n_rx = Hr.shape[1]
    for t in numba.prange(n_tx):
        for p in range(n_p):
            for r in range(n_rx):
                for k in range(n_samp):
                    out_re[t, r, k] += Gr[p, t, k] * Hr[p, r, k] - Gi[p, t, k] * Hi[p, r, k]
                    out_im[t, r, k] += Gr[p, t, k] * Hi[p, r, k] + Gi[p, t, k] * Hr[p, r, k]


def _channel_fast(paths: Paths, a: np.ndarray, tx_xy, rx_xy, chirp: FmcwChirp, f0: float, delta_s: float) -> np.ndarray:
    """Fast twin of :func:`_channel_exact`.

    With ``A_t = |tx_t - s1|``, ``B_r = |sk - rx_r|`` (exact per element) and
    offsets ``alpha_t = A_t - A_0``, ``beta_r = B_r - B_0`` from the first
    elements, the SPEC phase ``2 pi (f0 tau + S tau t'_n - S tau^2 / 2)`` splits
    exactly into a path term, a TX term ``alpha_t``, an RX term ``beta_r`` and
    the residual-video-phase cross term ``-2 pi S alpha_t beta_r / c^2``, which
    is dropped: below ``2 pi S |alpha| |beta| / c^2`` = 3.4e-5 rad over the
    cascade's apertures (6 cm TX, 10 cm RX) at 79 MHz/us, 3e-8 rad on a BOOST.
    The rest is a vectorisable sum ``Z[t, r, n] = sum_p G[p, t, n] H[p, r, n]``.
    Direct paths (not separable) use the scalar kernel.
    """
    n = chirp.n_samples
    S = float(chirp.slope_hz_per_s)
    dt = 1.0 / chirp.sample_rate_hz
    t0 = float(chirp.adc_start_s)
    out_re = np.zeros((len(tx_xy), len(rx_xy), n))
    out_im = np.zeros_like(out_re)
    d = np.asarray(paths.direct, bool)
    if d.any():
        sel = paths.select(np.nonzero(d)[0])
        ad = a[d]
        _accumulate(tx_xy, rx_xy, np.ascontiguousarray(sel.first, float), np.ascontiguousarray(sel.last, float),
                    np.ascontiguousarray(sel.mid, float), np.ascontiguousarray(sel.direct, bool),
                    np.ascontiguousarray(ad.real, float), np.ascontiguousarray(ad.imag, float), f0, S, t0, dt, n,
                    delta_s, out_re, out_im)
    idx = np.nonzero(~d)[0]
    chunk = max(1, min(2048, int(4e6 // (n * (len(tx_xy) + len(rx_xy))))))
    for s in _chunks(len(idx), chunk):
        ii = idx[s]
        m = len(ii)
        Gr = np.empty((m, len(tx_xy), n))
        Gi = np.empty_like(Gr)
        Hr = np.empty((m, len(rx_xy), n))
        Hi = np.empty_like(Hr)
        am = a[ii]
        _gh(tx_xy, rx_xy, np.ascontiguousarray(paths.first[ii], float), np.ascontiguousarray(paths.last[ii], float),
            np.ascontiguousarray(paths.mid[ii], float), np.ascontiguousarray(am.real, float),
            np.ascontiguousarray(am.imag, float), f0, S, t0, dt, delta_s, Gr, Gi, Hr, Hi)
        _contract(Gr, Gi, Hr, Hi, out_re, out_im)
    return out_re + 1j * out_im


def path_lengths(paths: Paths, tx_xy: np.ndarray, rx_xy: np.ndarray) -> np.ndarray:
    """Exact per-element path lengths ``L[p, t, r]`` (m)."""
    lt = np.linalg.norm(tx_xy[None, :, None] - paths.first[:, None, None], axis=-1)
    lr = np.linalg.norm(paths.last[:, None, None] - rx_xy[None, None, :], axis=-1)
    ld = np.linalg.norm(tx_xy[:, None] - rx_xy[None], axis=-1)[None]
    mid = paths.mid[:, None, None]
    return np.where(paths.direct[:, None, None], ld + mid, lt + mid + lr)


def _channel_exact(paths, a, tx_xy, rx_xy, chirp, f0, delta_s) -> np.ndarray:
    tn = chirp.sample_times
    S = chirp.slope_hz_per_s
    out = np.zeros((len(tx_xy), len(rx_xy), chirp.n_samples), complex)
    for s in _chunks(len(paths), 64):
        tau = path_lengths(paths.select(np.arange(s.start, s.stop)), tx_xy, rx_xy)[..., None] / C
        ph = 2 * np.pi * (f0 * tau + S * tau * (tn + delta_s) - S * tau**2 / 2)
        out += np.einsum("p,ptrn->trn", a[s], np.exp(1j * ph))
    return out


# -- captures ---------------------------------------------------------------------------------------
def counts_per_amplitude(wavelength: float, ref_counts: float = 1000.0) -> float:
    """System gain: counts per radar-equation amplitude (1 m^2 at 1 m monostatic -> ``ref_counts``)."""
    return ref_counts / (wavelength / (4 * np.pi) * np.sqrt(1 / (4 * np.pi)))


def noise_rms(snr_db: float, ref_counts: float = 1000.0) -> float:
    """Complex noise RMS (counts) for ``snr_db`` against the reference target (see module docstring)."""
    return float(ref_counts * 10 ** (-snr_db / 20))


def add_noise(iq: np.ndarray, rms: float, rng: np.random.Generator) -> np.ndarray:
    """``iq + n`` with circular complex Gaussian noise of RMS ``rms`` (complex64 result)."""
    out = np.empty(iq.shape, np.complex64)
    s = np.float32(rms / np.sqrt(2))
    out.real = rng.standard_normal(iq.shape, dtype=np.float32) * s
    out.imag = rng.standard_normal(iq.shape, dtype=np.float32) * s
    out += iq
    return out


def _floor_for(chirp: FmcwChirp, n_tx: int, n_rx: int, snr_db: float, ref_counts: float, gain: float) -> float:
    # a path 20 dB below the noise after full coherent integration is invisible
    g = np.sqrt(chirp.n_samples * n_tx * n_rx)
    return 0.1 * noise_rms(snr_db, ref_counts) / g / gain


def tdm_weights(n_tx: int, order: list[int] | None = None) -> np.ndarray:
    """TDM-MIMO TX weights: one configuration per TX in ``order`` (default all), (n_config, n_tx)."""
    order = list(range(n_tx)) if order is None else list(order)
    w = np.zeros((len(order), n_tx), complex)
    w[np.arange(len(order)), order] = 1.0
    return w


def visit_factors(sa: SceneArrays, paths: Paths, scatterers: np.ndarray, tx_ref: np.ndarray, rx_ref: np.ndarray
                  ) -> np.ndarray:
    """``sum over visits of |u_in + u_out|`` of each path at each of ``scatterers``: (P, n) (0 where not visited).

    ``u`` are unit vectors from the scatterer's nominal position to the
    previous / next path vertex (radar reference points or nominal positions).
    """
    out = np.zeros((len(paths), len(scatterers)))
    ids = paths.ids
    n_visit = (ids >= 0).sum(axis=1)
    for q, s in enumerate(scatterers):
        c = sa.pos[s]
        for v in range(3):
            hit = (ids[:, v] == s) & (n_visit > v)
            if not hit.any():
                continue
            prev = tx_ref[None].repeat(hit.sum(), 0) if v == 0 else sa.pos[ids[hit, v - 1]]
            last = n_visit[hit] == v + 1
            nxt = np.where(last[:, None], rx_ref[None], sa.pos[np.where(last, 0, ids[hit, min(v + 1, 2)])])
            ui = (prev - c) / np.linalg.norm(prev - c, axis=-1, keepdims=True)
            uo = (nxt - c) / np.linalg.norm(nxt - c, axis=-1, keepdims=True)
            out[hit, q] += np.linalg.norm(ui + uo, axis=-1)
    return out


@dataclass
class RadarCapture:
    """One simulated monostatic capture: ``iq`` (tx_config, frame, chirp, rx, sample) complex64 counts."""

    iq: np.ndarray
    tx_weights: np.ndarray
    paths: Paths
    clean: np.ndarray  # (tx_config, rx, sample) complex128, noise-free baseband of one chirp
    stats: dict
    z: np.ndarray  # (tx, rx, sample) complex128, per-TX-element response (counts, after the IF filter)


def simulate_radar(
    sa: SceneArrays,
    radar: RadarPose,
    chirp: FmcwChirp,
    tx_weights: np.ndarray,
    *,
    n_frames: int,
    n_chirps: int,
    rng: np.random.Generator,
    snr_db: float = 50.0,
    ref_counts: float = 1000.0,
    max_order: int = 3,
    method: Method = "fast",
    paths: Paths | None = None,
    reuse: RadarCapture | None = None,
    motion: dict[int, np.ndarray] | None = None,
) -> RadarCapture:
    """Simulate one radar capturing its own transmissions (TDM MIMO or TX beamforming).

    Parameters
    ----------
    tx_weights : ndarray (n_config, n_tx) complex
        SPEC section 1 TX weights per configuration (:func:`tdm_weights`, or
        :func:`radarflow.schemas.conventions.steering_weights` rows).
    n_frames, n_chirps : int
        Frames and chirps (loops) per configuration; the static scene repeats,
        the noise is drawn independently for every sample.
    reuse : RadarCapture, optional
        A capture of the same radar and chirp in a scene whose scatterers are
        the first ones of this scene (an empty room, then a person added):
        only the paths that differ (by scatterer ids) are evaluated,
        ``z = z_reuse - Z(paths gone) + Z(paths new)``; the result equals a
        fresh evaluation up to rounding.
    motion : dict of int -> ndarray (n_frames,), optional
        Per-frame radius change (m) of circle scatterers (index into ``sa``):
        breathing / sway of a person.  A path visiting scatterer ``s`` is
        shortened by ``b_s[f] |u_in + u_out|`` per visit (the glint point moves
        along its normal); the rest of the scene stays static.

    Returns
    -------
    RadarCapture
        ``iq`` (n_config, n_frames, n_chirps, n_rx, n_samples) complex64 counts.
    """
    tx_xy, rx_xy = radar.elements()
    w = np.asarray(tx_weights, complex)
    if w.ndim != 2 or w.shape[1] != len(tx_xy):
        raise ValueError(f"tx_weights shape {w.shape!r}; expected (n_config, {len(tx_xy)}) for {radar.model!r}")
    lam = chirp.wavelength_m
    gain = counts_per_amplitude(lam, ref_counts)
    used = np.nonzero(np.any(w != 0, axis=0))[0]
    if paths is None:
        paths = trace_paths(sa, radar, radar, wavelength=lam, max_order=max_order,
                            abs_floor=_floor_for(chirp, len(used), len(rx_xy), snr_db, ref_counts, gain))
    def channel(p: Paths) -> np.ndarray:
        L = p.ref_length(radar.xy, radar.xy)
        amp = p.amp * gain * if_response(chirp.slope_hz_per_s * L / C, chirp)
        z = np.zeros((len(tx_xy), len(rx_xy), chirp.n_samples), complex)
        if len(used) and len(p):
            z[used] = channel_response(p, tx_xy[used], rx_xy, chirp, amp=amp, method=method)
        return z

    if reuse is None or not np.all(np.any(reuse.tx_weights != 0, axis=0)[used]):
        z = channel(paths)
    else:
        old = {tuple(k): i for i, k in enumerate(reuse.paths.ids.tolist())}
        new = {tuple(k): i for i, k in enumerate(paths.ids.tolist())}
        gone = np.array(sorted(i for k, i in old.items() if k not in new), int)
        added = np.array(sorted(i for k, i in new.items() if k not in old), int)
        z = reuse.z - channel(reuse.paths.select(gone)) + channel(paths.select(added))
    clean = np.einsum("ct,trn->crn", w, z)
    shape = (w.shape[0], n_frames, n_chirps, len(rx_xy), chirp.n_samples)
    per_frame = clean[:, None, None]
    if motion:
        ids = np.array(sorted(motion), int)
        k = visit_factors(sa, paths, ids, radar.xy, radar.xy)  # (P, n_moving)
        sel = np.nonzero(np.any(k > 0, axis=1))[0]
        if len(sel):
            mov = paths.select(sel)
            z_mov = channel(mov)
            b = np.stack([np.broadcast_to(np.asarray(motion[i], float), (n_frames,)) for i in ids], -1)  # (F, n_moving)
            per_frame = np.empty((w.shape[0], n_frames, 1, len(rx_xy), chirp.n_samples), complex)
            for f in range(n_frames):
                moved = mov.select(np.arange(len(mov)))
                moved.mid = mov.mid - k[sel] @ b[f]
                per_frame[:, f, 0] = np.einsum("ct,trn->crn", w, z - z_mov + channel(moved))
    iq = add_noise(np.broadcast_to(per_frame.astype(np.complex64), shape), noise_rms(snr_db, ref_counts), rng)
    stats = dict(paths.stats, n_paths=len(paths), clipped=int(np.sum(np.abs(iq.real) > 32767) + np.sum(np.abs(iq.imag) > 32767)))
    return RadarCapture(iq, w, paths, clean, stats, z)


@dataclass(frozen=True)
class BistaticClock:
    """Clock offsets of one ordered pair (transmitting radar k -> receiving radar r), SPEC section 1.

    ``delta0_s`` fixed trigger delay of the receiver's ramp, ``cfo_hz`` carrier
    offset, ``rx_offset_hz`` the receiver's start-frequency offset
    (``f0_rx = f0_tx + rx_offset_hz + cfo_hz``), ``jitter_s`` per-chirp RMS delay jitter.
    """

    delta0_s: float = 0.0
    cfo_hz: float = 0.0
    rx_offset_hz: float = 0.0
    jitter_s: float = 0.0

    def df_hz(self, slope: float, eps_s: np.ndarray) -> np.ndarray:
        """``df = f0_rx - f0_tx - S delta`` per chirp (Hz)."""
        return self.rx_offset_hz + self.cfo_hz - slope * (self.delta0_s + eps_s)


MULDAR_RX_OFFSETS_HZ = np.array([[0.0, 0.6e6, 0.4e6], [0.9e6, 0.0, 0.5e6], [1.2e6, 1.0e6, 0.0]])
"""Receive start-frequency offsets of the public MulDar code (``FREQ_DELTA_SEQ``), receiving x transmitting."""


def draw_clocks(radars: list[RadarPose], chirp: FmcwChirp, rx_offsets_hz: np.ndarray, rng: np.random.Generator, *,
                jitter_s: float = 1e-9, cfo_max_hz: float = 20e3, beat_range: tuple[float, float] = (0.3, 0.6)
                ) -> dict[tuple[int, int], BistaticClock]:
    """Per ordered pair ``(k, r)``, ``k != r``, a :class:`BistaticClock` (see module Notes)."""
    S = chirp.slope_hz_per_s
    out = {}
    for k, tx in enumerate(radars):
        for r, rx in enumerate(radars):
            if k == r:
                continue
            cfo = rng.uniform(-cfo_max_hz, cfo_max_hz)
            target = rng.uniform(*beat_range) * chirp.sample_rate_hz
            tau_d = np.linalg.norm(tx.xy - rx.xy) / C
            off = float(rx_offsets_hz[r, k])
            delta0 = (S * tau_d + off + cfo - target) / S
            out[(k, r)] = BistaticClock(float(delta0), float(cfo), off, jitter_s)
    return out


def simulate_multistatic(
    sa: SceneArrays,
    radars: list[RadarPose],
    chirp: FmcwChirp,
    slots: list[tuple[int, int] | None],
    clocks: dict[tuple[int, int], BistaticClock],
    *,
    n_frames: int,
    rng: np.random.Generator,
    snr_db: float = 50.0,
    ref_counts: float = 1000.0,
    max_order: int = 2,
    method: Method = "fast",
) -> tuple[list[np.ndarray], dict]:
    """Simulate radars with separate clocks taking turns to transmit (MulDar slots).

    Parameters
    ----------
    slots : list of (radar index, tx element index) or None
        Who transmits in each slot (None: nobody, e.g. an absent radar).
    clocks : dict (k, r) -> BistaticClock
        Offsets per ordered pair (:func:`draw_clocks`).

    Returns
    -------
    iq : list of ndarray (slot, frame, 1, n_rx, n_samples) complex64, one per receiving radar
    info : dict
        ``paths[(k, r)]``, per-chirp ``eps_s``/``phi``/``df_hz`` arrays ``(slot, frame)`` per radar.

    Notes
    -----
    SPEC section 1 bistatic channel: every path contributes
    ``a exp(j 2 pi (f0_tx tau + S tau (t_n + delta) - S tau^2 / 2)) exp(j (2 pi df t_n + phi))``;
    the direct path between the radars is one of the paths; monostatic slots
    (k == r) have no offsets.  MULDAR section 5.1-5.2.
    """
    lam = chirp.wavelength_m
    gain = counts_per_amplitude(lam, ref_counts)
    S = chirp.slope_hz_per_s
    tn = chirp.sample_times
    rms = noise_rms(snr_db, ref_counts)
    n_slot = len(slots)
    elems = [r.elements() for r in radars]
    info: dict = {"paths": {}, "eps_s": {}, "phi": {}, "df_hz": {}}
    out = []
    cache: dict[tuple[int, int], tuple] = {}
    for r, rx in enumerate(radars):
        rx_xy = elems[r][1]
        clean = np.zeros((n_slot, n_frames, 1, len(rx_xy), chirp.n_samples), complex)
        eps_all = np.zeros((n_slot, n_frames))
        phi_all = np.zeros((n_slot, n_frames))
        df_all = np.zeros((n_slot, n_frames))
        for c, slot in enumerate(slots):
            if slot is None:
                continue
            k, e = slot
            clk = clocks.get((k, r), BistaticClock()) if k != r else BistaticClock()
            key = (k, r)
            if key not in cache:
                p = trace_paths(sa, radars[k], rx, wavelength=lam, max_order=max_order,
                                abs_floor=_floor_for(chirp, 1, len(rx_xy), snr_db, ref_counts, gain))
                L = p.ref_length(radars[k].xy, rx.xy)
                df0 = clk.df_hz(S, np.zeros(1))[0]
                amp = p.amp * gain * if_response(S * L / C + df0, chirp)
                tau_d = np.linalg.norm(radars[k].xy - rx.xy) / C
                cache[key] = (p, amp, tau_d)
                info["paths"][key] = p
            p, amp, tau_d = cache[key]
            tx_e = elems[k][0][e:e + 1]
            if k == r:
                z = channel_response(p, tx_e, rx_xy, chirp, amp=amp, method=method)[0]
                clean[c, :, 0] = z[None]
                continue
            eps = np.clip(rng.standard_normal(n_frames), -3, 3) * clk.jitter_s
            phi = rng.uniform(0, 2 * np.pi, n_frames)
            df = clk.df_hz(S, eps)
            eps_all[c], phi_all[c], df_all[c] = eps, phi, df
            if method == "exact":
                for f in range(n_frames):
                    z = channel_response(p, tx_e, rx_xy, chirp, amp=amp, delta_s=clk.delta0_s + eps[f], method="exact")[0]
                    clean[c, f, 0] = z * np.exp(1j * (2 * np.pi * df[f] * tn + phi[f]))
            else:
                z = channel_response(p, tx_e, rx_xy, chirp, amp=amp, delta_s=clk.delta0_s, method="fast")[0]
                rot = np.exp(1j * (2 * np.pi * (df[:, None] * tn[None] + S * eps[:, None] * tau_d) + phi[:, None]))
                clean[c, :, 0] = z[None] * rot[:, None, :]
        info["eps_s"][r], info["phi"][r], info["df_hz"][r] = eps_all, phi_all, df_all
        out.append(add_noise(clean.astype(np.complex64), rms, rng))
    return out, info


def main_lobe_contains(radar: RadarPose, weights_az_deg: list[float], xy: np.ndarray, chirp: FmcwChirp,
                       tx_index: list[int] | None = None) -> np.ndarray:
    """Whether global points ``xy`` (M, 2) lie inside the TX main lobe of any steered beam.

    The main lobe of a beam steered to ``theta_b`` over ``N`` TX with pitch ``d``
    is ``|sin theta - sin theta_b| < lambda / (N d)`` (first nulls).
    """
    t = element_table(radar.model, mirror_azimuth=radar.mirror_azimuth)
    idx = np.nonzero(~t.tx_elevated)[0] if tx_index is None else np.asarray(tx_index)
    y = np.sort(t.tx_pos[idx, 1])
    pitch = (y[-1] - y[0]) / max(len(y) - 1, 1)
    half = chirp.wavelength_m / (len(y) * pitch) if pitch > 0 else 2.0
    s = np.sin(np.deg2rad(radar.azimuth_deg(np.atleast_2d(xy))))
    inside = np.zeros(len(s), bool)
    front = np.abs(radar.azimuth_deg(np.atleast_2d(xy))) < 90
    for b in weights_az_deg:
        inside |= (np.abs(s - np.sin(np.deg2rad(b))) < half) & front
    return inside


__all__ = [
    "BistaticClock", "FmcwChirp", "METHODS", "MULDAR_RX_OFFSETS_HZ", "Paths", "RadarCapture", "RadarPose",
    "add_noise", "channel_response", "counts_per_amplitude", "draw_clocks", "element_gain", "if_response",
    "main_lobe_contains", "noise_rms", "path_lengths", "simulate_multistatic", "simulate_radar", "tdm_weights",
    "trace_paths", "visit_factors",
]
