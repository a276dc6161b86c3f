"""MULDAR multistatic imaging: synchronisation, mono/bistatic back-projection and fusion (eq. 3).

Entry point: :func:`muldar_image` with :class:`MuldarParams`.  Two presets:

``default`` (accurate)
    coarse alignment from the receive start-frequency offsets; per-chirp direct-path
    synchronisation with pose-steered beamforming (exact element positions, phases aligned at the
    band centre), global peak of a 4x zero-padded Hann spectrum refined by Newton steps on the DTFT
    (sub-Hz, sub-mrad on test data), the beamforming's frequency bias removed so RX0 is the reference;
    coherent average of all valid chirps; least-squares projection (Slepian basis) of the direct path
    and of relative paths ``-0.1 m <= rho <= 0.2 m``; exact carrier of every sample (``f0 + S t_n``)
    and the RVP term; Hann window; range profiles zero-padded 16x with band-centre carrier
    referencing and linear interpolation (within ~5e-4 of the exact sum); ``d0`` = the direct path
    to RX0 (the reference of the synchronisation) and 0 for monostatic channels; group images
    normalised by their channel count; ``lambda_mono = lambda_bistatic = 1``; front-half-plane FoV
    masks (mono: its radar; pair: both radars, applied after the coherent sum); threshold
    0.5 x max; ghost removal (:func:`remove_ghosts`, support 0.05); 192 x 192 over the chamfer extent.

``reference``
    the public MulDar code as muldar-code.md sections 3 and 6.1 describe it: per-frame first-peak
    sync to Fs/4 on the first 192 samples with a lambda/2 steering vector towards the pose centre
    (``reference_sync``), coherent average of all frames of the file (``frame_valid`` ignored, as
    ``readDCA1000Robust``), FFT-256 bins 0..69 zeroed and the ``iirnotch(1024, 10, fs=4096)``
    filtfilt (bistatic only), monostatic = raw average; per TX antenna a symmetric-Hann 1024-point
    profile, carrier ``lambda = C / f0`` at the start frequency, ``d0 = |tx - rx0|`` for every pair
    (monostatic too), ``ref_idx`` 256 / 0, clipped linear interpolation in float32, complex mean of
    the two TX images, ``3 sum|I_kk| + sum|I_ab + I_ba|``, no mask, strict threshold 0.5 x max, no
    ghost step, the 128 x 128 chamfer grid.  ``method="exact"`` under this preset swaps only the
    back-projection for the exact sum with the reference's own conventions (f0 carrier at sample 0,
    Fs/4 reference beat, no RVP, the same ``d0``), i.e. what its interpolation approximates.

Differences, default vs reference (each fixes a point of muldar-code.md section 5):
sub-bin instead of integer-bin sync; global instead of first peak; true element geometry instead
of lambda/2 steering; all 256 samples instead of 192; valid frames only; a projection instead of
rectangular zeroing plus a mixed-unit notch (no ringing, the negative-IF half and -Fs/4 untouched,
also applied to the monostatic channels); carrier at every sample instead of ``f0`` (the 271.7 MHz
``S t_adc`` offset and the 4.6 GHz sweep); RVP term; 16x band-centred instead of 4x
start-referenced profiles (interpolation error 6e-2 -> 5e-4); no monostatic ``d0`` bias; images
normalised by channel count with lambda 1 / 1 instead of 3 / 1 on raw sums; FoV masks; ghost removal;
finer grid.  Both presets take the start frequency from ``start_freq_hz`` (the recording's
``ramp_cfg.f0``) unless ``MuldarParams.start_freq_hz`` overrides it.
"""

from __future__ import annotations

import itertools
import json
from typing import Literal

import numpy as np
import pydantic
import scipy.ndimage
import xarray as xr

from radarflow.ops.backprojection import BackprojectionPlan, Channels, backproject_exact, backproject_reference
from radarflow.ops.detections import AlgorithmResult, Detection
from radarflow.ops.sync import (
    coarse_offsets_hz,
    direct_path_nu_offset,
    direct_path_steering,
    reference_filter,
    reference_sync,
    remove_coarse,
    suppress_low_paths,
    sync_chirps,
)
from radarflow.schemas.conventions import local_to_global

Preset = Literal["default", "reference"]
VARIANTS = ("muldar", "mono", "multi")
CHAMFER_GRID_X = (-0.834, 0.72)
CHAMFER_GRID_Y = (0.0, 1.7)

_PRESETS: dict[str, dict] = {
    "default": dict(
        grid_x_m=CHAMFER_GRID_X,
        grid_y_m=CHAMFER_GRID_Y,
        grid_shape=(192, 192),
        lambda_mono=1.0,
        lambda_bistatic=1.0,
        threshold=0.5,
        window="hann",
        upsample=16,
        interp="linear",
        sync_zero_pad=4,
        rho_min_m=0.2,
        rho_guard_m=0.1,
        fov_half_angle_deg=90.0,
        ghost_removal=True,
        ghost_support=0.05,
    ),
    "reference": dict(
        grid_x_m=CHAMFER_GRID_X,
        grid_y_m=CHAMFER_GRID_Y,
        grid_shape=(128, 128),
        lambda_mono=3.0,
        lambda_bistatic=1.0,
        threshold=0.5,
        window="hann",
        upsample=4,
        interp="linear",
        sync_zero_pad=16,
        rho_min_m=None,
        rho_guard_m=None,
        fov_half_angle_deg=None,
        ghost_removal=False,
        ghost_support=None,
    ),
}


class MuldarParams(pydantic.BaseModel, extra="forbid"):
    """Parameters of :func:`muldar_image`; a field left ``None`` takes the preset's value on construction.

    Attributes
    ----------
    preset : {"default", "reference"}
    method : {"fast", "exact"}
        ``exact`` runs the exact twins (literal back-projection sum; per-chirp sync loop).
    grid_x_m, grid_y_m : (min, max), m
        Image extent in the global frame (both presets: the public chamfer grid).
    grid_shape : (ny, nx)
        192 x 192 (default, the real-time grid) or 128 x 128 (reference).
    lambda_mono, lambda_bistatic : float
        Eq. 3 weights of the monostatic and bistatic pair images (1, 1 / 3, 1).
    threshold : float
        Point-cloud threshold as a fraction of each image's maximum (strict ``>``).
    rx_start_offsets_hz : 3 x 3 list, Hz, optional
        Receiving x transmitting radar start-frequency offsets for the coarse alignment (else the
        experiment attr of that name, else the dataset's ``start_freq_hz``).
    start_freq_hz : float, Hz, optional
        Override of the recordings' start frequency (SPEC section 2, MulDar's 77.01e9 vs 76.01e9).
    ave_frames : int, optional
        Average only the last ``ave_frames`` valid frames (the real-time viewer uses 4); all by default.
    window, upsample, interp, sync_zero_pad
        Back-projection window, zero-padding and interpolator; sync spectrum zero-padding.
    rho_min_m, rho_guard_m : float, m
        Relative path lengths ``-guard <= rho <= rho_min`` projected out (default preset).
    fov_half_angle_deg : float
        FoV mask half-angle about each radar's boresight (90 = front half-plane; 180 = no mask).
    ghost_removal : bool
        Drop MULDAR blobs inside bistatic coverage that the bistatic image does not support (sec. 6.5).
    ghost_support : float
        Minimum of ``multi / max(multi)`` inside a blob for it to count as supported.
    """

    preset: Preset = "default"
    method: Literal["fast", "exact"] = "fast"
    grid_x_m: tuple[float, float] | None = None
    grid_y_m: tuple[float, float] | None = None
    grid_shape: tuple[int, int] | None = None
    lambda_mono: float | None = None
    lambda_bistatic: float | None = None
    threshold: float | None = None
    rx_start_offsets_hz: list[list[float]] | None = None
    start_freq_hz: float | None = None
    ave_frames: int | None = None
    window: Literal["hann", "rect"] | None = None
    upsample: int | None = None
    interp: Literal["linear", "cubic"] | None = None
    sync_zero_pad: int | None = None
    rho_min_m: float | None = None
    rho_guard_m: float | None = None
    fov_half_angle_deg: float | None = None
    ghost_removal: bool | None = None
    ghost_support: float | None = None

    @pydantic.model_validator(mode="after")
    def _fill_preset(self) -> MuldarParams:
        """Every parameter left unset takes the preset's value, so ``model_dump()`` is fully resolved."""
        for k, v in _PRESETS[self.preset].items():
            if getattr(self, k) is None:
                object.__setattr__(self, k, v)
        return self

    def resolved(self) -> MuldarParams:
        """A copy with every ``None`` replaced by the preset's value (construction already does this)."""
        return MuldarParams(**self.model_dump())


class _Setup:
    """Numpy metadata of one scene: slots, elements (global), chirp constants."""

    def __init__(self, scene: xr.Dataset, p: MuldarParams):
        need = (
            "iq",
            "tx_weights",
            "tx_config_radar",
            "tx_pos",
            "rx_pos",
            "start_freq_hz",
            "slope_hz_per_s",
            "sample_rate_hz",
            "adc_start_s",
            "pose_xy",
            "pose_yaw_deg",
            "frame_valid",
        )
        missing = [n for n in need if n not in scene.variables]
        if missing:
            raise ValueError(f"scene lacks variable(s) {missing}; muldar_image needs {list(need)}")
        dims = ("radar", "tx_config", "frame", "chirp", "rx", "sample")
        if set(scene["iq"].dims) != set(dims):
            raise ValueError(
                f"scene iq has dims {scene['iq'].dims}; expected {dims} (select trial, pose and orientation first)"
            )
        self.nr = scene.sizes["radar"]
        self.tcr = np.asarray(scene["tx_config_radar"].values, int)
        bad = [int(t) for t in self.tcr if t >= self.nr]
        if bad:
            raise ValueError(f"tx_config_radar holds {bad!r}; valid: -1 (silent slot) or 0..{self.nr - 1}")
        self.active = [c for c in range(len(self.tcr)) if self.tcr[c] >= 0]
        if not self.active:
            raise ValueError("every slot is silent (tx_config_radar is -1 everywhere); nothing to image")
        wts = np.asarray(scene["tx_weights"].transpose("radar", "tx_config", "tx").values)
        self.elem = np.zeros(len(self.tcr), int)
        self.weight = np.ones(len(self.tcr), complex)
        for c in self.active:
            t = self.tcr[c]
            nz = np.flatnonzero(np.abs(wts[t, c]) > 0)
            if len(nz) != 1:
                raise ValueError(
                    f"slot {c}: transmitting radar {t} uses TX elements {nz.tolist()}; MULDAR needs exactly one per slot"
                )
            self.elem[c], self.weight[c] = nz[0], wts[t, c, nz[0]]
        for name in ("slope_hz_per_s", "sample_rate_hz", "adc_start_s"):
            v = np.asarray(scene[name].values, float)
            if not np.allclose(v, v[0], rtol=1e-9):
                raise ValueError(f"{name} differs between radars ({v.tolist()!r}); MULDAR needs one chirp")
        self.slope = float(scene["slope_hz_per_s"].values[0])
        self.fs = float(scene["sample_rate_hz"].values[0])
        self.t_adc = float(scene["adc_start_s"].values[0])
        self.n_s = scene.sizes["sample"]
        start = np.asarray(scene["start_freq_hz"].transpose("radar", "tx_config").values, float)
        self.f0_tx = start[np.maximum(self.tcr, 0), np.arange(len(self.tcr))]
        if p.start_freq_hz is not None:
            self.f0_tx = np.full(len(self.tcr), float(p.start_freq_hz))
        offsets = p.rx_start_offsets_hz
        if offsets is None and "rx_start_offsets_hz" in scene.attrs:
            offsets = (
                json.loads(scene.attrs["rx_start_offsets_hz"])
                if isinstance(scene.attrs["rx_start_offsets_hz"], str)
                else scene.attrs["rx_start_offsets_hz"]
            )
        self.coarse = coarse_offsets_hz(start, self.tcr, None if offsets is None else np.asarray(offsets, float))
        pose = np.asarray(scene["pose_xy"].transpose("radar", "xy").values, float)
        yaw = np.asarray(scene["pose_yaw_deg"].values, float)
        self.pose, self.yaw = pose, yaw
        txl = np.asarray(scene["tx_pos"].transpose("radar", "tx", "xy").values, float)
        rxl = np.asarray(scene["rx_pos"].transpose("radar", "rx", "xy").values, float)
        self.tx = np.stack([local_to_global(txl[r], pose[r], yaw[r]) for r in range(self.nr)])
        self.rx = np.stack([local_to_global(rxl[r], pose[r], yaw[r]) for r in range(self.nr)])
        self.pairs = list(itertools.combinations(range(self.nr), 2))

    def tx_xy(self, c: int) -> np.ndarray:
        return self.tx[self.tcr[c], self.elem[c]]

    def group(self, r: int, c: int) -> int:
        t = self.tcr[c]
        return r if t == r else self.nr + self.pairs.index((min(r, t), max(r, t)))


def _valid_weights(scene: xr.Dataset, ave_frames: int | None) -> xr.DataArray:
    valid = scene["frame_valid"].transpose("radar", "frame").astype(float)
    if ave_frames is not None:
        v = np.asarray(valid.values)
        rank = np.cumsum(v[:, ::-1], axis=1)[:, ::-1]  # valid frames at or after each frame
        valid = valid.copy(data=np.where(rank <= ave_frames, v, 0.0))
    return valid


def _sync_block(iq, coarse, steer, nu_off, bistatic, *, t_n, zero_pad, method):
    lead = iq.shape[:-2]
    sel = np.broadcast_to(bistatic, lead)
    out = np.array(iq, np.complex64)
    if sel.any():
        x = remove_coarse(iq, np.asarray(coarse)[..., None], t_n)[sel]  # phasors per slot, not per chirp
        steer_b = np.broadcast_to(steer, (*lead, steer.shape[-1]))[sel]
        synced, _, _ = sync_chirps(
            x, steer_b, nu_offset=np.broadcast_to(nu_off, lead)[sel], zero_pad=zero_pad, method=method
        )
        out[sel] = synced
    return out


def averaged_signals(scene: xr.Dataset, params: MuldarParams | None = None) -> xr.DataArray:
    """Synchronised, coherently averaged and filtered chirps per (radar, tx_config).

    Parameters
    ----------
    scene : Dataset
        ``ds.sel(trial=t, pose=0, orientation=0.0)`` of the SPEC FMCW dataset (numpy or dask).
    params : MuldarParams

    Returns
    -------
    DataArray (radar, tx_config, rx, sample) complex128: what the back-projection images, divided
    by the slot's TX weight.  Results do not depend on the dask chunking (sync is per chirp).
    """
    p = (params or MuldarParams()).resolved()
    st = _Setup(scene, p)
    iq = scene["iq"].transpose("radar", "tx_config", "frame", "chirp", "rx", "sample")
    if iq.chunks is not None:
        iq = iq.chunk({"rx": -1, "sample": -1})
    if p.preset == "reference":
        return _reference_average(iq, st, p.ave_frames)
    wts = _valid_weights(scene, p.ave_frames)
    t_n = st.t_adc + np.arange(st.n_s) / st.fs
    fc = float(np.mean(st.f0_tx)) + st.slope * (st.t_adc + st.n_s / (2 * st.fs))
    steer = np.ones((st.nr, len(st.tcr), iq.sizes["rx"]), complex)
    nu_off = np.zeros((st.nr, len(st.tcr)))
    for r in range(st.nr):
        for c in st.active:
            steer[r, c] = direct_path_steering(st.tx_xy(c), st.rx[r], fc)
            nu_off[r, c] = direct_path_nu_offset(st.tx_xy(c), st.rx[r], st.slope, st.fs)
    bist = (st.tcr[None, :] != np.arange(st.nr)[:, None]) & (st.tcr[None, :] >= 0)
    rc = ("radar", "tx_config")
    synced = xr.apply_ufunc(
        _sync_block,
        iq,
        xr.DataArray(st.coarse, dims=rc),
        xr.DataArray(steer, dims=(*rc, "rx")),
        xr.DataArray(nu_off, dims=rc),
        xr.DataArray(bist, dims=rc),
        input_core_dims=[["rx", "sample"], [], ["rx"], [], []],
        output_core_dims=[["rx", "sample"]],
        kwargs=dict(t_n=t_n, zero_pad=p.sync_zero_pad, method=p.method),
        dask="parallelized",
        output_dtypes=[np.complex64],
    )
    w = wts.astype(np.float32).broadcast_like(synced.isel(rx=0, sample=0, drop=True))
    avg = (synced * w).sum(("frame", "chirp")) / w.sum(("frame", "chirp"))
    avg = avg.transpose("radar", "tx_config", "rx", "sample").compute()
    out = np.asarray(avg.values, np.complex128) / st.weight[None, :, None, None]
    coherence = direct_path_coherence(out, steer, bist)
    out = suppress_low_paths(
        out, rho_min_m=p.rho_min_m, rho_guard_m=p.rho_guard_m, slope_hz_per_s=st.slope, fs_hz=st.fs
    )
    return xr.DataArray(
        out,
        dims=("radar", "tx_config", "rx", "sample"),
        coords={"radar": scene["radar"].values},
        attrs={"units": "1", "long_name": "synchronised, averaged, direct-path-suppressed chirp",
               "direct_path_coherence": json.dumps(np.round(coherence, 4).tolist())},
    )


def direct_path_coherence(avg: np.ndarray, steer: np.ndarray, bistatic: np.ndarray) -> np.ndarray:
    """How well the tone that synchronisation put at DC comes from the other radar's direction.

    After :func:`sync_chirps` the path it locked on is a DC tone.  Its receive-array signature
    ``x_m`` (the Hann-windowed DC bin of the averaged chirp, per rx) is compared with the direct
    path's steering weights ``w``: ``|sum_m w_m x_m| / (|w| |x|)``, 1 when the tone arrives from the
    transmitting radar's direction, lower when the sync locked on a reflection from elsewhere (the
    direct path blocked or below the noise).  NaN for monostatic slots.  A diagnostic, not used by
    the imaging.

    Parameters
    ----------
    avg : ndarray (radar, tx_config, rx, sample), the synchronised averaged chirps.
    steer : ndarray (radar, tx_config, rx), :func:`direct_path_steering` per slot.
    bistatic : ndarray (radar, tx_config) bool.
    """
    x = np.einsum("...n,n->...", avg, np.hanning(avg.shape[-1]))
    num = np.abs(np.sum(steer * x, axis=-1))
    den = np.linalg.norm(steer, axis=-1) * np.linalg.norm(x, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.where(den > 0, num / den, np.nan)
    return np.where(bistatic, c, np.nan)


def _reference_average(iq: xr.DataArray, st: _Setup, ave_frames: int | None) -> xr.DataArray:
    """Public-code averaging: raw mean (mono), per-frame sync then mean and filter (bistatic).

    Like ``readDCA1000Robust`` + ``_genBiStaticSAR`` every frame of the file is used (``frame_valid``
    is ignored; NaN samples count as the recorder's zero fill), or the last ``ave_frames``.
    """
    x = np.nan_to_num(np.asarray(iq.values, np.complex128))  # (radar, slot, frame, chirp, rx, sample)
    nr, n_c, n_f, n_k, n_rx, n_s = x.shape
    out = np.empty((nr, n_c, n_rx, n_s), complex)
    sel = np.arange(n_f) >= n_f - (ave_frames or n_f)
    for r in range(nr):
        for c in range(n_c):
            t = st.tcr[c]
            if t < 0:
                out[r, c] = 0
                continue
            data = x[r, c][sel].reshape(-1, n_rx, n_s).transpose(1, 0, 2)  # (rx, frames*chirps, sample)
            if t == r:
                out[r, c] = data.mean(1)
                continue
            ang = np.deg2rad(st.yaw[r]) - np.arctan2(*(st.pose[t] - st.pose[r])[::-1])
            avg = reference_sync(data, ang).mean(1)
            out[r, c] = reference_filter(avg)
    out /= st.weight[None, :, None, None]
    return xr.DataArray(
        out,
        dims=("radar", "tx_config", "rx", "sample"),
        attrs={"units": "1", "long_name": "reference-preset averaged chirp"},
    )


def _grid(p: MuldarParams) -> tuple[np.ndarray, np.ndarray]:
    ny, nx = p.grid_shape
    return np.linspace(*p.grid_x_m, nx), np.linspace(*p.grid_y_m, ny)


def muldar_channels(st: _Setup, p: MuldarParams) -> Channels:
    """The back-projection channels of every (receiving radar, slot, rx) in the preset's model."""
    tx, rx, d0, grp, scale, f_first, f_beat0 = [], [], [], [], [], [], []
    n_rx = st.rx.shape[1]
    groups = [st.group(r, c) for r in range(st.nr) for c in st.active]
    counts = np.bincount(groups, minlength=st.nr + len(st.pairs)) * n_rx
    ref = p.preset == "reference"
    for r in range(st.nr):
        for c in st.active:
            g = st.group(r, c)
            bist = st.tcr[c] != r
            e = st.tx_xy(c)
            for m in range(n_rx):
                tx.append(e)
                rx.append(st.rx[r, m])
                d0.append(np.hypot(*(e - st.rx[r, 0])) if (bist or ref) else 0.0)
                grp.append(g)
                scale.append(0.5 if ref else 1.0 / (st.n_s * counts[g]))
                f_first.append(st.f0_tx[c] if ref else st.f0_tx[c] + st.slope * st.t_adc)
                f_beat0.append(st.fs / 4 if (ref and bist) else 0.0)
    a = np.asarray
    return Channels(a(tx), a(rx), a(d0), a(grp), a(scale), a(f_first), a(f_beat0), st.slope, st.fs, rvp=not ref)


def group_images(
    scene: xr.Dataset,
    params: MuldarParams | None = None,
    *,
    signals: xr.DataArray | None = None,
    magnitude: bool = False,
) -> np.ndarray:
    """Complex images of every radar group ``(group, y, x)``: mono 0..n-1, then the pairs (a, b), a < b.

    Group ``k < n`` is ``I_kk``; group ``n + i`` is ``I_ab + I_ba`` for the i-th pair (eq. 3's inner sum).
    With ``magnitude`` the ``|I_g|`` (float) instead.
    """
    p = (params or MuldarParams()).resolved()
    st = _Setup(scene, p)
    sig = averaged_signals(scene, p) if signals is None else signals
    y = np.asarray(sig.transpose("radar", "tx_config", "rx", "sample").values)
    gx, gy = _grid(p)
    ch = muldar_channels(st, p)
    flat = y[:, st.active].reshape(-1, y.shape[-1])  # the order of muldar_channels
    if p.method == "exact":
        img = backproject_exact(flat, ch, gx, gy, window_name=p.window)
    elif p.preset == "reference":
        img = _reference_groups(y, st, p, gx, gy)
    else:
        plan = BackprojectionPlan(ch, gx, gy, y.shape[-1], window_name=p.window, upsample=p.upsample, interp=p.interp)
        return plan.magnitudes(flat) if magnitude else plan.images(flat)
    return np.abs(img) if magnitude else img


def _reference_groups(y, st: _Setup, p: MuldarParams, gx, gy) -> np.ndarray:
    out = np.zeros((st.nr + len(st.pairs), len(gy), len(gx)), np.complex64)
    for r in range(st.nr):
        for c in st.active:
            bist = st.tcr[c] != r
            img = backproject_reference(
                y[r, c],
                st.tx_xy(c),
                st.rx[r],
                gx,
                gy,
                f0_hz=st.f0_tx[c],
                fs_hz=st.fs,
                slope_hz_per_s=st.slope,
                ref_idx=p.upsample * st.n_s // 4 if bist else 0,
                nfft=p.upsample * st.n_s,
            )
            out[st.group(r, c)] += img / 2  # complex mean of the TX0 and TX2 images
    return out


def fov_masks(st: _Setup, gx: np.ndarray, gy: np.ndarray, half_angle_deg: float | None) -> np.ndarray:
    """Boolean ``(group, y, x)``: inside the FoV of the group's radar (mono) or of both radars (pair)."""
    xx, yy = np.meshgrid(gx, gy)
    per = []
    for r in range(st.nr):
        if half_angle_deg is None or half_angle_deg >= 180.0:
            per.append(np.ones(xx.shape, bool))
            continue
        ang = np.arctan2(yy - st.pose[r, 1], xx - st.pose[r, 0]) - np.deg2rad(st.yaw[r])
        per.append(np.abs(np.angle(np.exp(1j * ang))) <= np.deg2rad(half_angle_deg))
    return np.stack(per + [per[a] & per[b] for a, b in st.pairs])


def fuse(
    mag: np.ndarray, masks: np.ndarray, n_radar: int, lambda_mono: float, lambda_bistatic: float
) -> dict[str, np.ndarray]:
    """Eq. 3: ``muldar = lambda_mono sum_k |I_kk| + lambda_bistatic sum_(a<b) |I_ab + I_ba|``.

    ``mag (group, y, x)`` are the group magnitudes; returns the ``mono``, ``multi`` and ``muldar`` maps.

    Examples
    --------
    >>> mag = np.ones((6, 1, 2))  # 3 radars: groups 0..2 mono, 3..5 the pairs
    >>> fuse(mag, np.ones(mag.shape, bool), 3, 3.0, 1.0)["muldar"].tolist()
    [[12.0, 12.0]]
    """
    m = mag * masks
    mono = m[:n_radar].sum(0)
    multi = m[n_radar:].sum(0)
    return {"mono": mono, "multi": multi, "muldar": lambda_mono * mono + lambda_bistatic * multi}


def threshold_mask(image: np.ndarray, fraction: float) -> np.ndarray:
    """Pixels strictly above ``fraction * max`` (the public code's point cloud).

    >>> threshold_mask(np.array([0.2, 0.5, 1.0]), 0.5).tolist()
    [False, False, True]
    """
    peak = float(np.max(image)) if image.size else 0.0
    return image > fraction * peak if peak > 0 else np.zeros(image.shape, bool)


def remove_ghosts(mask: np.ndarray, multi: np.ndarray, coverage: np.ndarray, support: float) -> np.ndarray:
    """Section 6.5: drop blobs of ``mask`` that lie in bistatic coverage but have no bistatic support.

    A multipath ghost is seen by the monostatic channels only (reciprocal virtual sources), so a
    connected blob whose pixels are covered by at least one bistatic pair but whose peak of
    ``multi / max(multi)`` stays below ``support`` is removed; blobs outside every pair's coverage
    cannot be judged and are kept.

    Notes
    -----
    The paper removes ghosts "via simple thresholding" of the combined image; where a ghost is as
    strong as the real object in the monostatic images that is not enough, so this explicit test of
    bistatic support is our reading of the argument.
    """
    labels, n = scipy.ndimage.label(mask)
    if n == 0:
        return mask
    ref = float(multi.max()) or 1.0
    peak = scipy.ndimage.maximum(multi / ref, labels, index=np.arange(1, n + 1))
    cov = scipy.ndimage.maximum(coverage.astype(float), labels, index=np.arange(1, n + 1))
    drop = (np.asarray(cov) > 0) & (np.asarray(peak) < support)
    return mask & ~np.isin(labels, np.flatnonzero(drop) + 1)


def muldar_image(scene: xr.Dataset, params: MuldarParams) -> AlgorithmResult:
    """MULDAR imaging of one scene: point clouds and maps for ``muldar``, ``mono`` and ``multi``.

    Parameters
    ----------
    scene : Dataset
        ``ds.sel(trial=t, pose=0, orientation=0.0)`` of the SPEC FMCW dataset: iq(radar,
        tx_config, frame, chirp, rx, sample), one transmitting radar and TX element per slot.
    params : MuldarParams

    Returns
    -------
    AlgorithmResult
        ``detections``: every pixel above ``threshold x max`` of each variant's map, global frame,
        score = value / max (unit "1"); MULDAR after ghost removal.  ``maps``: Dataset with
        ``muldar``, ``mono``, ``multi`` (y, x) and ``ghost`` (pixels removed as ghosts).

    Notes
    -----
    MULDAR eq. 2 per channel, eq. 3 for the fusion (coherent within a radar pair, I_ab + I_ba,
    non-coherent across pairs, weights lambda); section 7's baselines Mono (monostatic groups only)
    and Multi (bistatic pairs only); section 6.5's ghost argument in :func:`remove_ghosts`.
    """
    p = params.resolved()
    st = _Setup(scene, p)
    gx, gy = _grid(p)
    sig = averaged_signals(scene, p)
    mag = group_images(scene, p, signals=sig, magnitude=True)
    masks = fov_masks(st, gx, gy, p.fov_half_angle_deg)
    maps = fuse(mag, masks, st.nr, p.lambda_mono, p.lambda_bistatic)
    dets: list[Detection] = []
    ghost = np.zeros(maps["muldar"].shape, bool)
    for v in VARIANTS:
        img = maps[v]
        keep = threshold_mask(img, p.threshold)
        if v == "muldar" and p.ghost_removal:
            kept = remove_ghosts(keep, maps["multi"], masks[st.nr :].any(0), p.ghost_support)
            ghost = keep & ~kept
            keep = kept
        peak = float(img.max()) or 1.0
        iy, ix = np.nonzero(keep)
        dets += [Detection(v, float(gx[j]), float(gy[i]), float(img[i, j] / peak), "1") for i, j in zip(iy, ix)]
    coords = {
        "y": ("y", gy, {"units": "m", "long_name": "global y"}),
        "x": ("x", gx, {"units": "m", "long_name": "global x"}),
    }
    names = {
        "muldar": "MULDAR fused image (eq. 3)",
        "mono": "sum of monostatic images (Mono baseline)",
        "multi": "sum of bistatic pair images (Multi baseline)",
    }
    ds = xr.Dataset(
        {v: (("y", "x"), maps[v].astype(np.float32), {"units": "1", "long_name": names[v]}) for v in VARIANTS}
        | {"ghost": (("y", "x"), ghost, {"units": "1", "long_name": "pixels removed as multipath ghosts"})},
        coords=coords,
        attrs={"params_json": p.model_dump_json()},
    )
    warnings = _sync_warnings(sig, st, scene)
    if warnings:
        ds.attrs["warnings"] = json.dumps(warnings)
    return AlgorithmResult(dets, ds, {"params": p.model_dump(), "warnings": warnings})


SYNC_COHERENCE_MIN = 0.7  # below this the synchronised tone does not come from the transmitting radar


def _sync_warnings(sig: xr.DataArray, st: _Setup, scene: xr.Dataset) -> list[str]:
    """One line per radar pair whose direct-path sync locked on something else (:func:`direct_path_coherence`)."""
    if "direct_path_coherence" not in sig.attrs:
        return []  # the reference preset's public-code sync
    coh = np.array(json.loads(sig.attrs["direct_path_coherence"]), float)
    names = [str(n) for n in scene["radar"].values]
    out = []
    for a, b in st.pairs:
        vals = [coh[r, c] for r in (a, b) for c in st.active if st.tcr[c] == (b if r == a else a)]
        vals = [v for v in vals if np.isfinite(v)]
        if vals and min(vals) < SYNC_COHERENCE_MIN:
            out.append(f"radars {names[a]!r} and {names[b]!r}: the direct-path sync locked on a tone that does not "
                       f"come from the other radar (receive-array coherence {min(vals):.2f}, 1 = the direct path); "
                       "the direct path is blocked or below the noise, so the multi and muldar images of this pair "
                       "are unreliable")
    return out
