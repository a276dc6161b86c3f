"""Range processing of one FMCW capture cell: averaging, window, background subtraction.

The output of this module is the per-configuration, per-receiver IF vector
``y(tx_config, rx, sample)`` that the matched filters of
:mod:`radarflow.ops.multibounce` consume (SPEC section 1 sign convention is
kept: nothing here changes the phase of a path).
"""

from __future__ import annotations

from typing import Literal

import dask
import numpy as np
import xarray as xr

WindowName = Literal["none", "hann", "hamming", "blackman"]
WINDOWS: tuple[str, ...] = ("none", "hann", "hamming", "blackman")


def window_taps(name: str, n: int) -> np.ndarray:
    """Fast-time window of length ``n`` (float64, peak 1).

    Examples
    --------
    >>> window_taps("none", 3)
    array([1., 1., 1.])
    >>> float(window_taps("hann", 5)[2])
    1.0
    """
    if name == "none":
        return np.ones(n)
    if name == "hann":
        return np.hanning(n) if n > 1 else np.ones(n)
    if name == "hamming":
        return np.hamming(n) if n > 1 else np.ones(n)
    if name == "blackman":
        return np.blackman(n) if n > 1 else np.ones(n)
    raise ValueError(f"window {name!r} is not known; valid windows: {', '.join(WINDOWS)}")


def average_chirps(iq: xr.DataArray, frame_valid: xr.DataArray | None = None) -> xr.DataArray:
    """Coherent mean over the valid frames and all chirps of one cell.

    Parameters
    ----------
    iq : DataArray (tx_config, frame, chirp, rx, sample), complex64
        IF samples of one capture cell (numpy or dask backed).
    frame_valid : DataArray (frame,), bool, optional
        Frames to use; all when omitted.  Invalid frames may hold NaN.

    Returns
    -------
    DataArray (tx_config, rx, sample), complex128
        The averaged IF vector (lazy when ``iq`` is dask backed).  The sum
        runs in complex128, so the result does not depend on the chunking
        beyond round-off at 1e-16.

    Notes
    -----
    Hydra averages across frames "to boost received signal-to-noise ratio"
    (section 5.1, footnote 3); for a static scene the chirps of a frame are
    equivalent too.

    Examples
    --------
    >>> da = xr.DataArray(np.ones((1, 2, 3, 1, 4), np.complex64),
    ...                   dims=("tx_config", "frame", "chirp", "rx", "sample"))
    >>> average_chirps(da).shape
    (1, 1, 4)
    """
    missing = {"frame", "chirp", "sample", "rx"} - set(iq.dims)
    if missing:
        raise ValueError(f"iq has dims {tuple(iq.dims)!r}; it lacks {sorted(missing)!r}")
    if frame_valid is None:
        valid = np.ones(iq.sizes["frame"], bool)
    else:
        valid = np.asarray(frame_valid.values, bool)  # small: computed once, not per use
    n_valid = int(valid.sum())
    if n_valid == 0:
        raise ValueError(f"no valid frame in this cell (frame_valid is all false over {iq.sizes['frame']} frames)")
    data = iq if valid.all() else iq.where(xr.DataArray(valid, dims=("frame",)), 0)
    # complex128 accumulation without a complex128 copy of the cube (numpy/dask sum with dtype)
    total = data.sum(("frame", "chirp"), dtype=np.complex128)
    out = total / (n_valid * iq.sizes["chirp"])
    out.attrs = {"units": "1", "long_name": "IF samples averaged over valid frames and chirps"}
    return out


def apply_window(y: xr.DataArray, window: str = "none") -> xr.DataArray:
    """Multiply ``y(..., sample)`` by a fast-time window (see :func:`window_taps`)."""
    taps = xr.DataArray(window_taps(window, y.sizes["sample"]), dims=("sample",))
    out = y * taps
    out.attrs = dict(y.attrs)
    return out


def subtract_background(y: xr.DataArray, y_background: xr.DataArray) -> xr.DataArray:
    """Coherent background subtraction ``y - y_background`` (same dims and sizes).

    ``y_background`` is the averaged IF vector of an empty-scene capture with
    the same radar, pose and orientation (SPEC section 2 ``background: true``).
    Hydra's around-corner experiment uses this to keep only the multi-bounce
    paths through the person (section 5.2).
    """
    for dim in y.dims:
        if y_background.sizes.get(dim) != y.sizes[dim]:
            raise ValueError(
                f"background has {dim}={y_background.sizes.get(dim)!r}; the cell has {dim}={y.sizes[dim]!r}"
            )
    out = y - y_background.transpose(*y.dims).data
    out.attrs = dict(y.attrs)
    return out


def cell_if_vectors(
    cell: xr.Dataset,
    *,
    window: str = "none",
    background: xr.Dataset | None = None,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Averaged, windowed IF vectors of a cell and of its background.

    Returns ``(y, y_background)`` as numpy (tx_config, rx, sample) complex128;
    ``y_background`` is None without a background cell.
    """
    def lazy(ds: xr.Dataset) -> xr.DataArray:
        fv = ds["frame_valid"] if "frame_valid" in ds else None
        return apply_window(average_chirps(ds["iq"], fv), window).transpose("tx_config", "rx", "sample")

    # one compute for the cell and its background: dask-backed chunks are read and reduced
    # concurrently; plain lazy arrays (Store.open(dask=False)) are read by .values below
    parts = dask.compute(lazy(cell), *([] if background is None else [lazy(background)]))
    y = np.asarray(parts[0].values)
    y_bg = None
    if background is not None:
        y_bg = np.asarray(parts[1].values)
        if y_bg.shape != y.shape:
            raise ValueError(f"background cell has shape {y_bg.shape!r}; the cell has {y.shape!r}")
    return y, y_bg
