"""MULDAR synchronisation of bistatic chirps between radars with separate clocks (section 5.1-5.2).

Model (SPEC section 1, bistatic channels): every path of a chirp received by radar R from radar T
contributes ``a exp(+j 2 pi (f0_tx tau + S tau (t_n + delta) - S tau^2 / 2)) exp(+j (2 pi df t_n + phi))``
with ``df = f0_rx - f0_tx - S delta`` and ``phi`` unknown per chirp; the direct path T -> R is one of
the paths.  The chain is

1. **coarse alignment** (:func:`coarse_offsets_hz`, :func:`remove_coarse`): remove the known part
   ``f0_rx - f0_tx`` of ``df`` (the receive start-frequency offsets that put the bistatic beat inside
   the IF band; from the dataset's ``start_freq_hz`` or the ``rx_start_offsets_hz`` option);
2. **fine direct-path synchronisation** (:func:`sync_chirps`): beamform the receiving radar's RX
   elements towards the transmitting element using the poses, find the direct-path peak on a
   zero-padded spectrum, refine it to a fraction of a bin, and remove its frequency and phase so the
   direct path becomes a phase-0 DC tone at the reference element RX0;
3. **coherent averaging** over chirps (done by the caller, :mod:`radarflow.ops.muldar`);
4. **direct-path suppression** (:func:`suppress_low_paths`): project out the tones of relative path
   lengths ``rho < rho_min`` (the direct path and the lowest bins).

After step 2 a path of length ``L`` reads ``exp(+j 2 pi (f_n (tau - tau0) - S (tau^2 - tau0^2) / 2))``
(``tau0`` the direct path to RX0): the model :class:`radarflow.ops.backprojection.Channels` images
with ``d0 = |tx - rx0|`` and ``f_beat0 = 0``; the remaining error is SPEC's small
``exp(+j 2 pi S delta (tau - tau0))``.

:func:`reference_sync` and :func:`reference_filter` are the public MulDar code's versions
(muldar-code.md sections 3.1-3.2), used by the ``reference`` preset.
"""

from __future__ import annotations

from typing import Literal

import numba as nb
import numpy as np
import scipy.fft
import scipy.optimize
import scipy.signal

from radarflow.schemas.conventions import C

Method = Literal["fast", "exact"]
METHODS = ("fast", "exact")


def coarse_offsets_hz(
    start_freq_hz: np.ndarray,
    tx_config_radar: np.ndarray,
    rx_start_offsets_hz: np.ndarray | None = None,
) -> np.ndarray:
    """Known receive start-frequency offsets ``f0_rx - f0_tx`` per (receiving radar, slot).

    Parameters
    ----------
    start_freq_hz : ndarray (radar, tx_config), Hz
        Start frequency each radar uses in each slot.
    tx_config_radar : ndarray (tx_config,), int
        Transmitting radar of each slot (-1: silent slot).
    rx_start_offsets_hz : ndarray (radar, radar), Hz, optional
        Receiving x transmitting radar offsets; overrides ``start_freq_hz`` (real recordings do not
        hold them).  The diagonal (monostatic) is ignored.

    Returns
    -------
    ndarray (radar, tx_config), Hz; 0 for the monostatic slots.

    Examples
    --------
    >>> f = np.array([[77e9, 77e9], [77e9 + 1e6, 77e9]])
    >>> coarse_offsets_hz(f, np.array([0, 1])).tolist()
    [[0.0, 0.0], [1000000.0, 0.0]]
    """
    f = np.asarray(start_freq_hz, float)
    tcr = np.asarray(tx_config_radar, int)
    n_r = f.shape[0]
    t = np.maximum(tcr, 0)  # -1: a silent slot, offset 0
    if rx_start_offsets_hz is None:
        out = f - f[t, np.arange(f.shape[1])][None, :]
    else:
        off = np.asarray(rx_start_offsets_hz, float)
        if off.shape != (n_r, n_r):
            raise ValueError(
                f"rx_start_offsets_hz has shape {off.shape}; expected ({n_r}, {n_r}) (receiving x transmitting radar)"
            )
        out = off[:, t]
    out = out.copy()
    out[t, np.arange(f.shape[1])] = 0.0
    out[:, tcr < 0] = 0.0
    return out


def remove_coarse(iq: np.ndarray, offset_hz: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """Multiply ``iq (..., sample)`` by ``exp(-j 2 pi offset t)``; ``offset_hz`` broadcasts to ``iq.shape[:-1]``."""
    ph = np.exp(-2j * np.pi * (np.asarray(offset_hz, float)[..., None] * np.asarray(t_s, float)))
    return (np.asarray(iq) * ph).astype(np.result_type(iq, np.complex64))


def direct_path_steering(tx_xy: np.ndarray, rx_xy: np.ndarray, carrier_hz: float) -> np.ndarray:
    """Beamforming weights ``(rx,)`` that phase the direct path TX -> RX m onto RX0.

    ``w_m = exp(-j 2 pi f_c (L_m - L_0) / C)`` with ``L_m = |tx - rx_m|`` (global frame, m): the
    conjugate of the direct path's SPEC phase relative to RX0 (section 5.2, "beamforming ability of the
    RX radar to focus on the direct path").
    """
    d = np.hypot(*(np.asarray(rx_xy, float) - np.asarray(tx_xy, float)).T)
    return np.exp(-2j * np.pi * carrier_hz * (d - d[0]) / C)


def direct_path_nu_offset(tx_xy: np.ndarray, rx_xy: np.ndarray, slope_hz_per_s: float, fs_hz: float) -> float:
    """Frequency (cycles/sample) by which the beamformed direct path sits above RX0's own direct path.

    Element m's direct beat is ``S L_m / C``; the beamformed peak lies at their mean, so the RX0 tone is
    ``nu_hat - mean_m S (L_m - L_0) / (C fs)`` (a 3 mm path bias at 20 deg if ignored).
    """
    d = np.hypot(*(np.asarray(rx_xy, float) - np.asarray(tx_xy, float)).T)
    return float(np.mean(d - d[0]) * slope_hz_per_s / (C * fs_hz))


def _dtft(b: np.ndarray, w: np.ndarray, nu: np.ndarray, order: int = 0):
    n = np.arange(b.shape[-1])
    e = np.exp(-2j * np.pi * nu[..., None] * n) * (w * b)
    d0 = e.sum(-1)
    if order == 0:
        return d0
    k = -2j * np.pi * n
    return d0, (e * k).sum(-1), (e * k * k).sum(-1)


def sync_chirps(
    iq: np.ndarray,
    steering: np.ndarray,
    *,
    nu_offset: np.ndarray | float = 0.0,
    zero_pad: int = 4,
    n_newton: int = 3,
    method: Method = "fast",
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fine direct-path synchronisation of every chirp (MULDAR section 5.2).

    Parameters
    ----------
    iq : ndarray (..., rx, sample), complex
        Coarsely aligned bistatic chirps.
    steering : ndarray (..., rx) or (rx,)
        Weights from :func:`direct_path_steering` (phases aligned at the band centre).
    nu_offset : float or ndarray (...,)
        :func:`direct_path_nu_offset`: subtracted from the beamformed peak to get RX0's tone.
    zero_pad : int
        Zero-padding factor of the peak search spectrum.
    n_newton : int
        Newton steps on the Hann-windowed DTFT magnitude that refine the peak below a bin.
    method : {"fast", "exact"}
        Vectorised FFT + Newton, or a per-chirp loop with a bounded scalar maximiser (the twin).

    Returns
    -------
    aligned : ndarray (..., rx, sample) complex64
        ``iq * exp(-j (2 pi nu n + phase))``: the direct path is a phase-0 DC tone at RX0.
    nu : ndarray (...,)
        RX0's direct-path frequency removed, cycles per sample (times fs for Hz), in [-0.5, 0.5).
    phase : ndarray (...,), rad
        RX0's direct-path phase at sample 0 removed (estimated at the window centre, where the
        band-centre steering phases are exact, and carried back to sample 0).

    Notes
    -----
    The paper's "rotate the signal back to the origin by e^{j 2 pi (Delta f t + Delta phi)}": here
    Delta f and Delta phi are estimated on the beamformed chirp as the maximiser of the windowed DTFT
    (found on a ``zero_pad``-times padded FFT, refined by Newton steps) and its phase.  The global
    maximum is used (the public code takes the *first* peak above 0.7 max, see :func:`reference_sync`).

    Examples
    --------
    >>> n = np.arange(64)
    >>> x = np.exp(2j * np.pi * (0.1 * n + 0.05))[None, None] * np.ones((1, 4, 1))
    >>> a, nu, ph = sync_chirps(x, np.ones(4))
    >>> round(float(nu[0]), 6), round(float(ph[0]), 4)
    (0.1, 0.3142)
    """
    if method not in METHODS:
        raise ValueError(f"method {method!r} is not known; valid: {', '.join(METHODS)}")
    x = np.asarray(iq)
    if x.ndim < 2:
        raise ValueError(f"iq has shape {x.shape}; expected (..., rx, sample)")
    steer = np.broadcast_to(np.asarray(steering), x.shape[:-1])
    w = np.hanning(x.shape[-1])
    if method == "fast":
        return _sync_fast(x, steer, np.broadcast_to(np.asarray(nu_offset, float), x.shape[:-2]), w, zero_pad, n_newton)
    b = np.einsum("...m,...mn->...n", steer, x)
    nu, amp = _peak_exact(b, w, zero_pad)
    n_c = (x.shape[-1] - 1) / 2
    phase_c = np.angle(amp) + 2 * np.pi * nu * n_c  # nu wrapped to [-0.5, 0.5): n_c is half-integer
    nu = nu - nu_offset
    phase = np.angle(np.exp(1j * (phase_c - 2 * np.pi * nu * n_c)))
    nu = (nu + 0.5) % 1.0 - 0.5
    n = np.arange(x.shape[-1])
    rot = np.exp(-1j * (2 * np.pi * nu[..., None] * n + phase[..., None]))
    return (x * rot[..., None, :]).astype(np.complex64), nu, phase


def _sync_fast(x, steer, nu_offset, w, zero_pad, n_newton):
    lead = x.shape[:-2]
    xf = np.ascontiguousarray(x.reshape(-1, *x.shape[-2:]), np.complex64)
    sf = np.ascontiguousarray(steer.reshape(-1, x.shape[-2]), np.complex64)
    b = np.einsum("cm,cmn->cn", sf, xf)
    n_fft = zero_pad * x.shape[-1]
    spec = scipy.fft.fft(b * w.astype(np.float32), n=n_fft, axis=-1, workers=-1)
    nu0 = np.abs(spec).argmax(-1) / n_fft
    out = np.empty_like(xf)
    nu = np.empty(len(xf))
    phase = np.empty(len(xf))
    _refine_rotate(
        xf, b, w, nu0, np.ascontiguousarray(nu_offset.reshape(-1), float), n_newton, 1.0 / n_fft, out, nu, phase
    )
    return out.reshape(x.shape), nu.reshape(lead), phase.reshape(lead)


@nb.njit(parallel=True, cache=True)
def _refine_rotate(x, b, w, nu0, nu_off, n_newton, max_step, out, nu_out, ph_out):
    n_ch, n_rx, n_s = x.shape
    n_c = (n_s - 1) / 2
    w_sum = w.sum()
    for c in nb.prange(n_ch):
        nu = nu0[c]
        d = 0j
        for it in range(n_newton + 1):
            z = np.exp(-2j * np.pi * nu)
            zn = 1.0 + 0j
            d = 0j
            d1 = 0j
            d2 = 0j
            for n in range(n_s):
                term = w[n] * complex(b[c, n]) * zn
                k = -2j * np.pi * n
                d += term
                d1 += k * term
                d2 += k * k * term
                zn *= z
            if it == n_newton:
                break
            g = 2 * (d.real * d1.real + d.imag * d1.imag)
            h = 2 * (abs(d1) ** 2 + d.real * d2.real + d.imag * d2.imag)
            if h < 0:
                nu += min(max(-g / h, -max_step), max_step)
        nu = (nu + 0.5) % 1.0 - 0.5
        phase_c = np.angle(d / w_sum) + 2 * np.pi * nu * n_c
        nu = nu - nu_off[c]
        ph = phase_c - 2 * np.pi * nu * n_c
        ph = np.angle(np.exp(1j * ph))
        nu_out[c] = (nu + 0.5) % 1.0 - 0.5
        ph_out[c] = ph
        z = np.exp(-2j * np.pi * nu)
        zn = np.exp(-1j * ph)
        for n in range(n_s):
            for m in range(n_rx):
                out[c, m, n] = x[c, m, n] * zn
            zn *= z


def _peak_exact(b: np.ndarray, w: np.ndarray, zero_pad: int):
    n_fft = zero_pad * b.shape[-1]
    flat = b.reshape(-1, b.shape[-1])
    nus = np.empty(len(flat))
    for i, row in enumerate(flat):
        spec = np.fft.fft(row * w, n_fft)
        k = int(np.argmax(np.abs(spec)))
        res = scipy.optimize.minimize_scalar(
            lambda v, row=row: -abs(_dtft(row, w, np.array(v))),
            bounds=((k - 1) / n_fft, (k + 1) / n_fft),
            method="bounded",
            options={"xatol": 1e-10},
        )
        nus[i] = res.x
    nu = ((nus + 0.5) % 1.0 - 0.5).reshape(b.shape[:-1])
    return nu, _dtft(b, w, nu) / w.sum()


def suppress_low_paths(
    signal: np.ndarray,
    *,
    rho_min_m: float,
    rho_guard_m: float,
    slope_hz_per_s: float,
    fs_hz: float,
    f_beat0_hz: float = 0.0,
) -> np.ndarray:
    """Project out the tones of relative path lengths ``-rho_guard <= rho <= rho_min`` (direct path, lowest bins).

    Parameters
    ----------
    signal : ndarray (..., sample), complex
        Synchronised (averaged) chirps, ``rho = 0`` at beat ``f_beat0_hz``.
    rho_min_m, rho_guard_m : float, m
        Upper and (negative side) lower edge of the suppressed band of relative path lengths.

    Returns
    -------
    ndarray, same shape: ``signal - Q Q^H signal`` with ``Q`` an orthonormal basis of the discrete
    prolate spheroidal (Slepian) sequences concentrated on that band plus one native bin (``fs / W``)
    each side (tones in the band drop by >= 30 dB) and of three narrow ones at ``rho = 0`` (the
    direct path itself drops by ~80 dB); a target at ``rho = 0.4 m`` keeps ~90 % of its amplitude,
    beyond 0.6 m > 96 %.

    Notes
    -----
    Section 5.2/6.1 only say the direct path is suppressed; the public code zeroes FFT bins 0..69 and
    notches Fs/4 (:func:`reference_filter`), which rings and also hits -Fs/4.  A least-squares
    projection removes exactly the span of those tones and nothing orthogonal to it.
    """
    x = np.asarray(signal)
    n_s = x.shape[-1]
    per_m = n_s * slope_hz_per_s / (C * fs_hz)  # native bins per metre of path
    k0 = f_beat0_hz / fs_hz * n_s
    lo, hi = k0 - rho_guard_m * per_m, k0 + rho_min_m * per_m
    n = np.arange(n_s)
    half_bw = (hi - lo) / 2 + 1.0  # native bins, one bin of margin each side
    band = scipy.signal.windows.dpss(n_s, half_bw, int(np.ceil(2 * half_bw)) + 1).T
    band = band * np.exp(2j * np.pi * (lo + hi) / 2 * n / n_s)[:, None]
    direct = scipy.signal.windows.dpss(n_s, 0.5, 3).T * np.exp(2j * np.pi * k0 * n / n_s)[:, None]
    basis, _ = np.linalg.qr(np.concatenate([direct, band], axis=1))
    coef = x @ basis.conj()
    return (x - coef @ basis.T).astype(np.result_type(x, np.complex64))


def reference_sync(data: np.ndarray, ref_ang_rad: float) -> np.ndarray:
    """The public code's per-frame first-peak synchronisation (``bistatic.sync_signal``).

    Parameters
    ----------
    data : ndarray (rx, frame, sample), complex
        One TX antenna's chirps as received by the other radar.
    ref_ang_rad : float
        ``deg2rad(yaw_R) - atan2(y_T - y_R, x_T - x_R)``: the TX radar seen from R's boresight,
        positive clockwise.

    Returns
    -------
    ndarray (rx, frame, sample) complex128: the direct path moved to Fs/4 (bin 1024 of 4096) with
    phase 0, frame by frame (muldar-code.md section 3.1: lambda/2 steering on the first 192 samples,
    FFT 4096, ``find_peaks`` with height >= 0.7 max and prominence >= 0.5 max, first peak else argmax,
    integer bins).
    """
    x = np.asarray(data, np.complex128)
    n_rx, n_f, n_s = x.shape
    steer = np.exp(-1j * np.pi * np.arange(n_rx) * np.sin(ref_ang_rad))
    out = np.empty_like(x)
    n = np.arange(n_s)
    for f in range(n_f):
        ref = (steer[:, None] * x[:, f, : n_s - 64]).sum(0)
        spec = np.fft.fft(ref, 4096)
        mag = np.abs(spec)
        peaks, _ = scipy.signal.find_peaks(mag, height=0.7 * mag.max(), prominence=0.5 * mag.max())
        idx = int(peaks[0]) if len(peaks) else int(np.argmax(mag))
        df = (1024 - idx) / 4096
        da = 0.0 - np.angle(spec[idx])
        out[:, f, :] = x[:, f, :] * np.exp(1j * (2 * np.pi * df * n + da))
    return out


def reference_filter(avesig: np.ndarray) -> np.ndarray:
    """The public code's bistatic direct-path suppression (``bistatic._genBiStaticSAR``).

    ``avesig (..., sample=256)``: FFT_256, zero bins 0..69, IFFT_256, then
    ``filtfilt(*iirnotch(1024, 10, fs=4096), axis=-1, method="gust")`` (a real notch at +-Fs/4 with a
    3-dB width of Fs/40; muldar-code.md section 3.2).
    """
    spec = np.fft.fft(np.asarray(avesig, np.complex128), 256, axis=-1)
    spec[..., 0:70] = 0
    x = np.fft.ifft(spec, axis=-1)
    b, a = scipy.signal.iirnotch(1024, 10, fs=4096)
    return scipy.signal.filtfilt(b, a, x, axis=-1, method="gust")
