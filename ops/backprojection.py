"""Monostatic and bistatic FMCW back-projection (MULDAR eq. 2) with an exact twin.

Signal model
------------
Every channel ``c`` (one TX element, one RX element, one chirp slot) holds ``W``
IF samples that, after synchronisation (``radarflow.ops.sync``), follow

    y_c[n] = sum_paths a * exp(+j 2 pi [ (f_first + S n / fs) rho / C
                                         + f_beat0 n / fs
                                         - rvp * S (tau^2 - tau0^2) / 2 ])

with ``rho = |p - tx_c| + |p - rx_c| - d0_c`` the path length relative to the
channel's reference length ``d0_c`` (MULDAR eq. 2: the direct path for a
bistatic channel, 0 for a monostatic one in the default preset),
``tau = (rho + d0_c) / C``, ``tau0 = d0_c / C``, ``f_first`` the carrier at the
first ADC sample (``f0 + S t_adc`` for the SPEC section 1 model) and
``f_beat0`` the beat frequency at which ``rho = 0`` sits (0 after the default
synchronisation, ``fs / 4`` after the public code's).  For a monostatic channel
with ``d0 = 0``, ``f_beat0 = 0`` and ``rvp = True`` this is exactly SPEC
section 1's ``model_n(L)``.

The image of a channel group ``g`` is the coherent matched-filter sum

    I_g(p) = sum_{c in g} scale_c * sum_n w[n] y_c[n] * conj(model_c,n(p))

``method="exact"`` evaluates that double sum literally (float64, every
exponential computed); ``method="fast"`` forms zero-padded range profiles once
per channel and interpolates them (see :class:`BackprojectionPlan`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numba as nb
import numpy as np
import scipy.fft

from radarflow.schemas.conventions import C

Method = Literal["fast", "exact"]
Interp = Literal["linear", "cubic"]
WindowName = Literal["hann", "rect"]
METHODS = ("fast", "exact")
INTERPS = ("linear", "cubic")
WINDOWS = ("hann", "rect")


@dataclass(frozen=True)
class Channels:
    """Geometry and signal-model constants of the channels to image.

    Attributes
    ----------
    tx_xy, rx_xy : ndarray (ch, 2), m
        TX and RX element positions in the global frame.
    d0_m : ndarray (ch,), m
        Reference path length subtracted from every hypothesised path (eq. 2's ``d0``).
    group : ndarray (ch,), int
        Output image each channel is coherently summed into (``0 .. n_group - 1``).
    scale : ndarray (ch,), complex
        Per-channel weight of the sum (e.g. ``1 / (W * n_channels_in_group)``).
    f_first_hz : ndarray (ch,), Hz
        Carrier frequency at the first ADC sample.
    f_beat0_hz : ndarray (ch,), Hz
        Beat frequency of ``rho = 0``.
    slope_hz_per_s, fs_hz : float
        Chirp slope and complex sample rate (common to all channels).
    rvp : bool
        Include the residual-video-phase term ``-S (tau^2 - tau0^2) / 2``.
    """

    tx_xy: np.ndarray
    rx_xy: np.ndarray
    d0_m: np.ndarray
    group: np.ndarray
    scale: np.ndarray
    f_first_hz: np.ndarray
    f_beat0_hz: np.ndarray
    slope_hz_per_s: float
    fs_hz: float
    rvp: bool = True

    def __post_init__(self):
        n = len(self.tx_xy)
        for name in ("rx_xy", "d0_m", "group", "scale", "f_first_hz", "f_beat0_hz"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"Channels.{name} has {len(getattr(self, name))} entries; tx_xy has {n}")

    @property
    def n_channels(self) -> int:
        return len(self.tx_xy)

    @property
    def n_groups(self) -> int:
        return int(np.max(self.group)) + 1 if len(self.group) else 0


def window(name: str, n: int) -> np.ndarray:
    """Sample window ``(n,)``: ``hann`` (numpy's symmetric Hann, as the public MulDar code) or ``rect``."""
    if name == "hann":
        return np.hanning(n)
    if name == "rect":
        return np.ones(n)
    raise ValueError(f"window {name!r} is not known; valid: {', '.join(WINDOWS)}")


def _check(signal: np.ndarray, ch: Channels, method: str) -> np.ndarray:
    if method not in METHODS:
        raise ValueError(f"method {method!r} is not known; valid: {', '.join(METHODS)}")
    sig = np.asarray(signal)
    if sig.ndim != 2 or sig.shape[0] != ch.n_channels:
        raise ValueError(f"signal has shape {sig.shape}; expected (channels={ch.n_channels}, samples)")
    return sig


def backproject(
    signal: np.ndarray,
    channels: Channels,
    grid_x: np.ndarray,
    grid_y: np.ndarray,
    *,
    method: Method = "fast",
    window_name: WindowName = "hann",
    upsample: int = 16,
    interp: Interp = "linear",
) -> np.ndarray:
    """Back-project ``signal`` onto the grid, one coherent image per channel group.

    Parameters
    ----------
    signal : ndarray (ch, sample), complex
        Synchronised IF samples, one row per channel.
    channels : Channels
        Geometry and model constants.
    grid_x, grid_y : ndarray (nx,), (ny,), m
        Pixel centres in the global frame.
    method : {"fast", "exact"}
        Interpolated range profiles, or the literal double sum.
    window_name : {"hann", "rect"}
        Sample window ``w[n]``.
    upsample, interp
        Zero-padding factor and interpolator of the fast method.

    Returns
    -------
    ndarray (group, y, x), complex
        ``I_g(p)`` (complex64 for ``fast``, complex128 for ``exact``).

    Notes
    -----
    MULDAR eq. 2, ``s(p) = sum_ij S_ij(rho / dr) exp(j 2 pi rho / lambda_0)``, written in the
    SPEC section 1 sign convention (matched filter = conjugate of the model) and with the
    exact carrier of every sample instead of the start-frequency wavelength ``lambda_0``.

    Examples
    --------
    >>> ch = Channels(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros(1), np.zeros(1, int),
    ...               np.ones(1), np.full(1, 77e9), np.zeros(1), 4e13, 2e6)
    >>> backproject(np.ones((1, 8)), ch, np.array([0.0]), np.array([1.0]), method="exact").shape
    (1, 1, 1)
    """
    sig = _check(signal, channels, method)
    if method == "exact":
        return backproject_exact(sig, channels, grid_x, grid_y, window_name=window_name)
    plan = BackprojectionPlan(
        channels, grid_x, grid_y, sig.shape[1], window_name=window_name, upsample=upsample, interp=interp
    )
    return plan.images(sig)


def backproject_exact(
    signal: np.ndarray, channels: Channels, grid_x: np.ndarray, grid_y: np.ndarray, *, window_name: WindowName = "hann"
) -> np.ndarray:
    """The literal matched-filter sum (the exact twin): float64, every exponential evaluated.

    Returns ndarray (group, y, x) complex128; see :func:`backproject`.
    """
    sig = _check(signal, channels, "exact")
    w = window(window_name, sig.shape[1])
    ch = channels
    out = np.zeros((ch.n_groups, len(grid_y), len(grid_x)), np.complex128)
    _exact_kernel(
        np.ascontiguousarray(sig, np.complex128),
        w,
        np.asarray(ch.tx_xy, float),
        np.asarray(ch.rx_xy, float),
        np.asarray(ch.d0_m, float),
        np.asarray(ch.group, np.int64),
        np.asarray(ch.scale, np.complex128),
        np.asarray(ch.f_first_hz, float),
        np.asarray(ch.f_beat0_hz, float),
        float(ch.slope_hz_per_s),
        float(ch.fs_hz),
        bool(ch.rvp),
        np.asarray(grid_x, float),
        np.asarray(grid_y, float),
        out,
    )
    return out


@nb.njit(parallel=True, cache=True)
def _exact_kernel(sig, w, tx, rx, d0, group, scale, f_first, f_beat0, slope, fs, rvp, gx, gy, out):
    n_ch, n_s = sig.shape
    for iy in nb.prange(len(gy)):
        for ix in range(len(gx)):
            px = gx[ix]
            py = gy[iy]
            for c in range(n_ch):
                length = np.hypot(px - tx[c, 0], py - tx[c, 1]) + np.hypot(px - rx[c, 0], py - rx[c, 1])
                rho = length - d0[c]
                tau = length / C
                tau0 = d0[c] / C
                acc = 0j
                for n in range(n_s):
                    t = n / fs
                    cyc = (f_first[c] + slope * t) * rho / C + f_beat0[c] * t
                    if rvp:
                        cyc -= slope * (tau * tau - tau0 * tau0) / 2
                    acc += w[n] * sig[c, n] * np.exp(-2j * np.pi * cyc)
                out[group[c], iy, ix] += scale[c] * acc


class BackprojectionPlan:
    """Precomputed geometry for imaging many frames with the same channels and grid.

    The fast method: with a band-centre carrier ``f_ref = f_first + S n_ref / fs``
    (``n_ref = (W - 1) / 2``), the inner sum over samples of channel ``c`` is the
    centred range profile ``P_c(m) = e^{+j 2 pi n_ref m / N} FFT_N(w y_c)(m)`` at the
    fractional bin ``m = N (S rho / (C fs) + f_beat0 / fs)``, times the carrier
    ``exp(-j 2 pi f_ref rho / C)``.  The carrier splits into one phasor per TX element
    and one per RX element (precomputed here for every pixel), and every factor that
    depends on ``rho`` alone (the RVP term, a per-channel carrier difference, ``d0``,
    ``scale``) is folded into the profile samples, so a frame costs one FFT per
    channel plus one interpolation and two complex products per pixel and channel.

    Parameters
    ----------
    channels : Channels
    grid_x, grid_y : ndarray, m
    n_sample : int
        ``W``, samples per channel.
    window_name : {"hann", "rect"}
    upsample : int
        ``U``; ``N = U W``.  The linear-interpolation error relative to the peak is about
        ``pi^2 E[nu^2] / (3 U^2)`` (``docs: reference/performance.md``): 4e-4 at U = 16 with Hann.
    interp : {"linear", "cubic"}
        Linear or Keys cubic (a = -0.5) interpolation of the profile.
    """

    def __init__(
        self,
        channels: Channels,
        grid_x: np.ndarray,
        grid_y: np.ndarray,
        n_sample: int,
        *,
        window_name: WindowName = "hann",
        upsample: int = 16,
        interp: Interp = "linear",
    ):
        if interp not in INTERPS:
            raise ValueError(f"interp {interp!r} is not known; valid: {', '.join(INTERPS)}")
        if int(upsample) < 1:
            raise ValueError(f"upsample {upsample!r} must be a positive integer")
        ch = channels
        self.channels = ch
        self.n_sample = int(n_sample)
        self.n_fft = int(upsample) * self.n_sample
        self.interp = interp
        self.window = window(window_name, self.n_sample)
        gx = np.asarray(grid_x, float)
        gy = np.asarray(grid_y, float)
        self.shape = (len(gy), len(gx))
        s, fs, n = float(ch.slope_hz_per_s), float(ch.fs_hz), self.n_fft
        n_ref = (self.n_sample - 1) / 2
        f_first = np.asarray(ch.f_first_hz, float)
        self.f_ref = float(np.mean(f_first)) + s * n_ref / fs
        bins_per_m = n * s / (C * fs)
        # element tables: unique TX / RX positions
        tx_u, tx_i = np.unique(np.round(np.asarray(ch.tx_xy, float), 12), axis=0, return_inverse=True)
        rx_u, rx_i = np.unique(np.round(np.asarray(ch.rx_xy, float), 12), axis=0, return_inverse=True)
        elems = np.concatenate([tx_u, rx_u])
        xx, yy = gx[None, None, :], gy[None, :, None]
        dist = np.hypot(xx - elems[:, 0, None, None], yy - elems[:, 1, None, None])  # (e, y, x)
        self._a = (dist * bins_per_m).astype(np.float32)
        ph = np.exp(-2j * np.pi * ((dist * (self.f_ref / C)) % 1.0))
        self._ph = ph.astype(np.complex64)
        self._phre = np.ascontiguousarray(ph.real, np.float32)
        self._phim = np.ascontiguousarray(ph.imag, np.float32)
        self._ch_tx = tx_i.reshape(-1).astype(np.int64)
        self._ch_rx = (rx_i.reshape(-1) + len(tx_u)).astype(np.int64)
        # per-channel bin offset: m = a_tx + a_rx - b_c
        d0 = np.asarray(ch.d0_m, float)
        fb = np.asarray(ch.f_beat0_hz, float)
        b = d0 * bins_per_m - fb * n / fs
        lo = np.empty(ch.n_channels)
        hi = np.empty(ch.n_channels)
        for c in range(ch.n_channels):
            m = self._a[self._ch_tx[c]].astype(float) + self._a[self._ch_rx[c]] - b[c]
            lo[c], hi[c] = m.min(), m.max()
        taps = 2 if interp == "cubic" else 1  # margin: float32 rounding of a_tx + a_rx - b in the kernel
        self._m_lo = int(np.floor(lo.min())) - taps - 2
        m_len = int(np.ceil(hi.max())) + taps + 3 - self._m_lo
        self._b = (b + self._m_lo).astype(np.float32)
        # profile gather and folded factors (ch, M)
        m_int = self._m_lo + np.arange(m_len)
        self._kidx = np.mod(m_int, n)
        rho = (m_int[None, :] * fs / n - fb[:, None]) * C / s  # rho at the integer bins
        fold = np.exp(2j * np.pi * n_ref * m_int[None, :] / n)
        fold = fold * np.exp(-2j * np.pi * (f_first[:, None] + s * n_ref / fs - self.f_ref) * rho / C)
        fold = fold * np.exp(2j * np.pi * ((self.f_ref * d0 / C - n_ref * fb / fs) % 1.0))[:, None]
        if ch.rvp:
            tau = (rho + d0[:, None]) / C
            tau0 = d0[:, None] / C
            fold = fold * np.exp(1j * np.pi * s * (tau**2 - tau0**2))
        self._fold = (fold * np.asarray(ch.scale, complex)[:, None]).astype(np.complex64)
        self._group = np.asarray(ch.group, np.int64)
        self.n_groups = ch.n_groups
        # channels sorted by (group, tx element): blocks share the TX phasor, groups share the sum
        order = np.lexsort((self._ch_tx, self._group))
        key = self._group[order] * (len(elems) + 1) + self._ch_tx[order]
        starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
        self._order = order.astype(np.int64)
        self._blk = np.r_[starts, len(order)].astype(np.int64)
        self._blk_tx = self._ch_tx[order[starts]]
        self._gblk = np.searchsorted(self._group[order[starts]], np.arange(self.n_groups + 1)).astype(np.int64)

    def profiles(self, signal: np.ndarray) -> np.ndarray:
        """Folded range profiles ``(ch, M)`` complex64 of one frame's ``signal (ch, W)``."""
        sig = np.asarray(signal)
        if sig.shape != (self.channels.n_channels, self.n_sample):
            raise ValueError(
                f"signal has shape {sig.shape}; the plan expects {(self.channels.n_channels, self.n_sample)}"
            )
        x = (sig * self.window).astype(np.complex64)
        spec = scipy.fft.fft(x, n=self.n_fft, axis=-1, workers=-1)
        return spec[:, self._kidx] * self._fold

    def images(self, signal: np.ndarray) -> np.ndarray:
        """Complex group images ``(group, y, x)`` complex64 of one frame."""
        prof = self.profiles(signal)
        if self.interp == "cubic":
            out = np.zeros((self.n_groups, *self.shape), np.complex64)
            _bp_cubic(
                prof, self._a, self._ph, self._ch_rx, self._b, self._order, self._blk, self._blk_tx, self._gblk, out
            )
            return out
        re, im = self._linear(prof)
        return re + 1j * im

    def magnitudes(self, signal: np.ndarray) -> np.ndarray:
        """``|I_g|`` ``(group, y, x)`` float32 of one frame (the input of eq. 3)."""
        if self.interp == "cubic":
            return np.abs(self.images(signal))
        return self._linear(self.profiles(signal), magnitude=True)[0]

    def _linear(self, prof: np.ndarray, magnitude: bool = False) -> tuple[np.ndarray, np.ndarray]:
        pd = np.empty((*prof.shape, 4), np.float32)
        pd[..., 0] = prof.real
        pd[..., 1] = prof.imag
        d = np.empty_like(prof)
        d[:, :-1] = prof[:, 1:] - prof[:, :-1]
        d[:, -1] = 0
        pd[..., 2] = d.real
        pd[..., 3] = d.imag
        re = np.empty((self.n_groups, *self.shape), np.float32)
        im = np.empty_like(re)
        _bp_linear(
            pd,
            self._a,
            self._phre,
            self._phim,
            self._ch_rx,
            self._b,
            self._order,
            self._blk,
            self._blk_tx,
            self._gblk,
            magnitude,
            re,
            im,
        )
        return re, im


@nb.njit(inline="always")
def _keys(prof, c, m):
    i0 = int(m)
    f = m - np.float32(i0)
    h = np.float32(0.5)
    one = np.float32(1.0)
    w0 = ((-h * f + one) * f - h) * f
    w1 = (np.float32(1.5) * f - np.float32(2.5)) * f * f + one
    w2 = ((np.float32(-1.5) * f + np.float32(2.0)) * f + h) * f
    w3 = (h * f - h) * f * f
    return w0 * prof[c, i0 - 1] + w1 * prof[c, i0] + w2 * prof[c, i0 + 1] + w3 * prof[c, i0 + 2]


@nb.njit(parallel=True, fastmath=True, cache=True)
def _bp_cubic(prof, a, ph, ch_rx, b, order, blk, blk_tx, gblk, out):
    """Keys-cubic kernel (the ``interp="cubic"`` option): one fused loop per pixel and channel."""
    n_g = len(gblk) - 1
    ny, nx = out.shape[1], out.shape[2]
    for iy in nb.prange(ny):
        acc = np.empty(nx, np.complex64)
        part = np.empty(nx, np.complex64)
        for g in range(n_g):
            acc[:] = 0
            for k in range(gblk[g], gblk[g + 1]):
                t = blk_tx[k]
                part[:] = 0
                for j in range(blk[k], blk[k + 1]):
                    c = order[j]
                    r = ch_rx[c]
                    bc = b[c]
                    for ix in range(nx):
                        m = a[t, iy, ix] + a[r, iy, ix] - bc
                        part[ix] += _keys(prof, c, m) * ph[r, iy, ix]
                for ix in range(nx):
                    acc[ix] += part[ix] * ph[t, iy, ix]
            out[g, iy, :] = acc


@nb.njit(parallel=True, fastmath=True, cache=True)
def _bp_linear(pd, a, phre, phim, ch_rx, b, order, blk, blk_tx, gblk, magnitude, out_re, out_im):
    """Linear interpolation on value/difference pairs ``pd (ch, M, 4) = [Re P, Im P, Re dP, Im dP]``,
    split into a vectorised index pass, a scalar gather pass and a vectorised interpolate-and-accumulate
    pass (1.3-1.5x faster than one fused scalar loop on this machine).  With ``magnitude`` it writes
    ``|I_g|`` to ``out_re`` and leaves ``out_im`` alone."""
    n_g = len(gblk) - 1
    ny, nx = out_re.shape[1], out_re.shape[2]
    for iy in nb.prange(ny):
        acc_r = np.empty(nx, np.float32)
        acc_i = np.empty(nx, np.float32)
        par_r = np.empty(nx, np.float32)
        par_i = np.empty(nx, np.float32)
        idx = np.empty(nx, np.int32)
        fr = np.empty(nx, np.float32)
        g = np.empty((4, nx), np.float32)
        for gg in range(n_g):
            acc_r[:] = 0
            acc_i[:] = 0
            for k in range(gblk[gg], gblk[gg + 1]):
                t = blk_tx[k]
                par_r[:] = 0
                par_i[:] = 0
                at = a[t, iy]
                for j in range(blk[k], blk[k + 1]):
                    c = order[j]
                    ar = a[ch_rx[c], iy]
                    qr = phre[ch_rx[c], iy]
                    qi = phim[ch_rx[c], iy]
                    q = pd[c]
                    bc = b[c]
                    for ix in range(nx):
                        m = at[ix] + ar[ix] - bc
                        i0 = np.int32(m)
                        idx[ix] = i0
                        fr[ix] = m - np.float32(i0)
                    for ix in range(nx):
                        i0 = idx[ix]
                        g[0, ix] = q[i0, 0]
                        g[1, ix] = q[i0, 1]
                        g[2, ix] = q[i0, 2]
                        g[3, ix] = q[i0, 3]
                    for ix in range(nx):
                        f = fr[ix]
                        vr = g[0, ix] + f * g[2, ix]
                        vi = g[1, ix] + f * g[3, ix]
                        par_r[ix] += vr * qr[ix] - vi * qi[ix]
                        par_i[ix] += vr * qi[ix] + vi * qr[ix]
                tr = phre[t, iy]
                ti = phim[t, iy]
                for ix in range(nx):
                    acc_r[ix] += par_r[ix] * tr[ix] - par_i[ix] * ti[ix]
                    acc_i[ix] += par_r[ix] * ti[ix] + par_i[ix] * tr[ix]
            if magnitude:
                for ix in range(nx):
                    out_re[gg, iy, ix] = np.sqrt(acc_r[ix] * acc_r[ix] + acc_i[ix] * acc_i[ix])
            else:
                out_re[gg, iy, :] = acc_r
                out_im[gg, iy, :] = acc_i


def backproject_reference(
    signal: np.ndarray,
    tx_xy: np.ndarray,
    rx_xy: np.ndarray,
    grid_x: np.ndarray,
    grid_y: np.ndarray,
    *,
    f0_hz: float,
    fs_hz: float,
    slope_hz_per_s: float,
    ref_idx: int,
    nfft: int = 1024,
) -> np.ndarray:
    """The public MulDar code's ``sar.bistatic_sar_bp_numpy`` (= its CuPy twin), line for line.

    Parameters
    ----------
    signal : ndarray (rx, sample), complex
        One TX antenna's averaged (and, bistatically, synced and filtered) samples.
    tx_xy : ndarray (2,), m
        The TX antenna, global frame.
    rx_xy : ndarray (rx, 2), m
        The RX antennas; ``d0 = |tx - rx[0]|`` (RX0 only, as the public code).
    f0_hz : float
        Carrier of the matched filter, ``lambda = C / f0`` (the public code's ``ramp_cfg.f0``).
    ref_idx : int
        Profile bin of ``rho = 0`` (256 bistatic, 0 monostatic).

    Returns
    -------
    ndarray (y, x) complex64
        ``sum_m s_m(p) exp(-j 2 pi r_m / lambda)`` with ``s_m`` linearly interpolated on the
        symmetric-Hann-windowed ``nfft``-point FFT at ``clip(r / dr + ref_idx, 0, nfft - 2)``,
        geometry in float32, no normalisation (muldar-code.md section 3.3).
    """
    x = np.asarray(signal, np.complex128)
    X = np.fft.fft(x * np.hanning(x.shape[-1]), n=nfft, axis=-1)
    dr = C * (fs_hz / nfft) / slope_hz_per_s
    tx = np.asarray(tx_xy, np.float32).reshape(2)
    rx = np.asarray(rx_xy, np.float32)
    d0 = np.float32(np.linalg.norm(tx - rx[0]))
    gxx, gyy = np.meshgrid(np.asarray(grid_x, np.float32), np.asarray(grid_y, np.float32))
    r_tx = np.sqrt((gxx - tx[0]) ** 2 + (gyy - tx[1]) ** 2)
    k = 2 * np.pi / (C / f0_hz)
    img = np.zeros(gxx.shape, np.complex128)
    for m in range(rx.shape[0]):
        r = r_tx + np.sqrt((gxx - rx[m, 0]) ** 2 + (gyy - rx[m, 1]) ** 2) - d0
        idx = np.clip(r / np.float32(dr) + np.float32(ref_idx), 0, nfft - 2)
        i0 = np.floor(idx).astype(np.int64)
        frac = idx - i0
        s = (1 - frac) * X[m, i0] + frac * X[m, i0 + 1]
        img += s * np.exp(-1j * k * r)
    return img.astype(np.complex64)
