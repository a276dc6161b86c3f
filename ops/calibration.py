"""MULDAR one-shot pose calibration (section 5.3, eq. 1).

One common object is placed at ``J >= 3`` places.  Every radar locates it in its own local frame
(monostatic back-projection around the expected position, peak refined on a zoomed grid; the
paper uses MUSIC for the same purpose), and the poses ``u_i = [x, y, yaw]`` of every radar but the
reference are the least-squares solution of eq. 1,

    min_U  sum_{i, j} | p_hat_j^i(u_i) - p_bar_j |^2,   p_bar_j = mean_i p_hat_j^i(u_i),

with ``p_hat_j^i(u_i)`` radar ``i``'s local estimate of place ``j`` mapped to the global frame by
``u_i``; the reference radar's pose is held fixed (the global origin by SPEC convention).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import scipy.optimize
import xarray as xr

from radarflow.ops.backprojection import Channels, backproject
from radarflow.schemas.conventions import global_to_local, local_to_global


def _mono_signal(scene: xr.Dataset, r: int) -> tuple[np.ndarray, Channels]:
    tcr = np.asarray(scene["tx_config_radar"].values, int)
    slots = np.flatnonzero(tcr == r)
    if len(slots) == 0:
        raise ValueError(f"radar index {r!r} transmits in no slot; tx_config_radar is {tcr.tolist()!r}")
    iq = scene["iq"].transpose("radar", "tx_config", "frame", "chirp", "rx", "sample")
    valid = np.asarray(scene["frame_valid"].transpose("radar", "frame").values[r], bool)
    x = np.asarray(iq.isel(radar=r, tx_config=slots).values, np.complex128)[:, valid].mean(axis=(1, 2))
    wts = np.asarray(scene["tx_weights"].transpose("radar", "tx_config", "tx").values)[r]
    txl = np.asarray(scene["tx_pos"].transpose("radar", "tx", "xy").values, float)[r]
    rxl = np.asarray(scene["rx_pos"].transpose("radar", "rx", "xy").values, float)[r]
    slope = float(scene["slope_hz_per_s"].values[r])
    fs = float(scene["sample_rate_hz"].values[r])
    t_adc = float(scene["adc_start_s"].values[r])
    f0 = np.asarray(scene["start_freq_hz"].transpose("radar", "tx_config").values, float)[r, slots]
    n_rx, n_s = x.shape[1], x.shape[2]
    tx, rx, f_first, sig = [], [], [], []
    for k, c in enumerate(slots):
        e = int(np.argmax(np.abs(wts[c])))
        for m in range(n_rx):
            tx.append(txl[e])
            rx.append(rxl[m])
            f_first.append(f0[k] + slope * t_adc)
            sig.append(x[k, m] / wts[c, e])
    n = len(tx)
    ch = Channels(
        np.asarray(tx),
        np.asarray(rx),
        np.zeros(n),
        np.zeros(n, int),
        np.full(n, 1.0 / (n * n_s)),
        np.asarray(f_first),
        np.zeros(n),
        slope,
        fs,
    )
    return np.asarray(sig), ch


def locate_object(
    scene: xr.Dataset,
    radar: int,
    center_local: np.ndarray,
    *,
    half_size_m: float = 0.3,
    n_grid: int = 41,
    n_zoom: int = 2,
    radius_m: float = 0.0,
    method: Literal["fast", "exact"] = "fast",
) -> np.ndarray:
    """Locate the one strong object near ``center_local`` in ``radar``'s local frame.

    Parameters
    ----------
    scene : Dataset
        One scene (radar, tx_config, frame, chirp, rx, sample) with the object in it.
    radar : int
        Index of the radar; its monostatic slots are used.
    center_local : ndarray (2,), m
        Expected position, radar-local frame (+x boresight).
    half_size_m, n_grid, n_zoom
        Search square ``center +- half_size`` on ``n_grid^2`` pixels, then ``n_zoom`` zooms by 10x
        around the peak.
    radius_m : float
        Object radius (a cylinder's nearest surface reflects): added along the line of sight.

    Returns
    -------
    ndarray (2,), m: the object centre in the radar-local frame.
    """
    sig, ch = _mono_signal(scene, radar)
    c = np.asarray(center_local, float)
    half = half_size_m
    for _ in range(n_zoom + 1):
        gx = np.linspace(c[0] - half, c[0] + half, n_grid)
        gy = np.linspace(c[1] - half, c[1] + half, n_grid)
        img = np.abs(backproject(sig, ch, gx, gy, method=method, upsample=16)[0])
        iy, ix = np.unravel_index(int(np.argmax(img)), img.shape)
        c = np.array([gx[ix], gy[iy]])
        half = 2 * half / (n_grid - 1) * 2
    return c * (1 + radius_m / np.hypot(*c))


def calibrate_poses(
    local_estimates: np.ndarray,
    initial_poses: np.ndarray,
    *,
    reference: int = 0,
) -> np.ndarray:
    """Solve eq. 1 for the poses of every radar but ``reference``.

    Parameters
    ----------
    local_estimates : ndarray (radar, place, 2), m
        Each radar's estimate of the object at each place, in its local frame.
    initial_poses : ndarray (radar, 3)
        ``[x_m, y_m, yaw_deg]`` starting values (the reference radar's is kept).
    reference : int
        Index of the fixed radar.

    Returns
    -------
    ndarray (radar, 3): calibrated ``[x_m, y_m, yaw_deg]``.

    Examples
    --------
    >>> pts = np.array([[0.0, 1.0], [0.5, 1.2], [-0.4, 0.9]])
    >>> true = np.array([[0, 0, 90.0], [0.7, 0.3, 135.0]])
    >>> est = np.stack([global_to_local(pts, t[:2], t[2]) for t in true])
    >>> np.round(calibrate_poses(est, true + [[0, 0, 0], [0, 0.05, 8.0]]), 6).tolist()[1]
    [0.7, 0.3, 135.0]
    """
    est = np.asarray(local_estimates, float)
    init = np.asarray(initial_poses, float)
    n_r, n_p = est.shape[:2]
    if est.shape != (n_r, n_p, 2) or init.shape != (n_r, 3):
        raise ValueError(
            f"local_estimates {est.shape} / initial_poses {init.shape}: expected (radar, place, 2) / (radar, 3)"
        )
    if n_p < 3:
        raise ValueError(f"pose calibration needs the object at >= 3 places; got {n_p!r}")
    free = [i for i in range(n_r) if i != reference]

    def poses_of(u):
        out = init.copy()
        out[free] = u.reshape(-1, 3)
        return out

    def residual(u):
        ps = poses_of(u)
        glob = np.stack([local_to_global(est[i], ps[i, :2], ps[i, 2]) for i in range(n_r)])
        return (glob - glob.mean(0)).ravel()

    x_scale = np.tile([0.01, 0.01, 1.0], len(free))
    sol = scipy.optimize.least_squares(residual, init[free].ravel(), x_scale=x_scale, xtol=1e-12, ftol=1e-12)
    return poses_of(sol.x)


def calibrate_from_scenes(
    scenes: list[xr.Dataset],
    guesses_xy: np.ndarray,
    *,
    initial_poses: np.ndarray | None = None,
    reference: int = 0,
    radius_m: float = 0.0,
    half_size_m: float = 0.3,
) -> tuple[np.ndarray, np.ndarray]:
    """Locate the object in every scene with every radar and solve eq. 1.

    Parameters
    ----------
    scenes : list of Dataset
        One scene per object place (``ds.sel(trial=..., pose=0, orientation=0.0)``).
    guesses_xy : ndarray (place, 2), m
        Rough global positions of the object (e.g. where it was put).
    initial_poses : ndarray (radar, 3), optional
        ``[x, y, yaw_deg]``; default the first scene's ``pose_xy`` / ``pose_yaw_deg``.

    Returns
    -------
    poses : ndarray (radar, 3); local_estimates : ndarray (radar, place, 2)
    """
    if initial_poses is None:
        s0 = scenes[0]
        initial_poses = np.column_stack([s0["pose_xy"].transpose("radar", "xy").values, s0["pose_yaw_deg"].values])
    init = np.asarray(initial_poses, float)
    est = np.zeros((len(init), len(scenes), 2))
    for j, (scene, guess) in enumerate(zip(scenes, np.asarray(guesses_xy, float))):
        ref_local = locate_object(
            scene,
            reference,
            global_to_local(guess, init[reference, :2], init[reference, 2]),
            half_size_m=half_size_m,
            radius_m=radius_m,
        )
        est[reference, j] = ref_local
        centre = local_to_global(ref_local, init[reference, :2], init[reference, 2])
        for i in range(len(init)):
            if i != reference:
                est[i, j] = locate_object(
                    scene,
                    i,
                    global_to_local(centre, init[i, :2], init[i, 2]),
                    half_size_m=half_size_m,
                    radius_m=radius_m,
                )
    return calibrate_poses(est, init, reference=reference), est
