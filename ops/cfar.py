"""Two-dimensional ordered-statistic CFAR (OS-CFAR) on range-azimuth power maps.

Clutter at a cell is the median of the training cells: the ``window x window``
neighbourhood minus the ``guard x guard`` block around (and including) the
cell under test.  The target-to-clutter ratio is ``TCR = power / clutter``;
cells with ``TCR >= threshold * max(TCR)`` are detections (Hydra section
4.3.1: 17 x 17 window, 7 x 7 guard, threshold 0.5 x the maximum TCR).

Conventions (interpretations written down):

* The median of ``n`` training cells is the order statistic of 0-based rank
  ``n // 2`` (the upper median for even ``n``; ``scipy.ndimage.median_filter``
  and ``rank_filter(..., 120)`` on the 240-cell ring use the same rank).
* Edges: training cells outside the map (and cells flagged invalid, e.g.
  masked) are left out, so ``n`` shrinks near edges and masks.
  ``wrap=True`` makes azimuth (the last axis) periodic, for 360-degree maps.
* ``scale="db"`` reports ``10 log10(TCR)`` and applies the threshold to the dB
  values (``TCR_dB >= threshold * max TCR_dB``); ``"linear"`` (default)
  applies it to the linear ratio.
* A clutter level of zero is floored at ``1e-12 * max(power)`` so the TCR is
  finite and scale invariant.

``method="fast"`` is a numba sliding two-level histogram (Huang /
Perreault-Hebert, with Huang's incremental search on the coarse level) over
4096 equal-population levels of the map's global rank: it finds the level of
the median and then the exact value among the ~P/4096
pixels of that level, so it returns exactly the clutter of ``method="exact"``
(a gather-and-sort over every cell), not a quantised approximation.
"""

from __future__ import annotations

from typing import Literal

import numba as nb
import numpy as np
import xarray as xr
from numpy.lib.stride_tricks import sliding_window_view
from scipy import ndimage

Scale = Literal["linear", "db"]
SCALES: tuple[str, ...] = ("linear", "db")
CfarMethod = Literal["fast", "exact"]
_LEVELS = 4096
_SHIFT = 6
_FINE = 1 << _SHIFT
_FLOOR = 1e-12


def _check(power: np.ndarray, window: int, guard: int, wrap: bool, method: str) -> None:
    if power.ndim != 2:
        raise ValueError(f"power has shape {power.shape!r}; expected a 2-D (range, azimuth) map")
    if window % 2 != 1 or guard % 2 != 1 or not 1 <= guard < window:
        raise ValueError(f"window={window!r}, guard={guard!r}: both must be odd with 1 <= guard < window")
    if wrap and power.shape[1] < window:
        raise ValueError(f"wrap needs at least window={window} azimuth cells; the map has {power.shape[1]}")
    if method not in ("fast", "exact"):
        raise ValueError(f"method {method!r} is not known; valid methods: fast, exact")


@nb.njit(inline="always")
def _col(j, dc, na, wrap):
    c = j + dc
    if wrap:
        if c < 0:
            return c + na
        if c >= na:
            return c - na
        return c
    if c < 0 or c >= na:
        return -1
    return c


@nb.njit(inline="always")
def _update(fine, coarse, levt, col, r0, r1, sign, cb):
    """Add (sign=1) or remove a column's cells; returns (count change, change below coarse bin cb)."""
    n = 0
    below = 0
    for i in range(r0, r1 + 1):
        q = levt[col, i]
        if q >= 0:
            fine[q] += sign
            coarse[q >> _SHIFT] += sign
            n += sign
            below += sign if (q >> _SHIFT) < cb else 0
    return n, below


@nb.njit(parallel=True, cache=True)
def _clutter_fast(x, levt, rows, cols, mval, mvalid, starts, hw, hg, wrap, out):
    """Sliding ring histogram along azimuth; ``levt`` (azimuth, range) holds -1 for invalid cells."""
    nr, na = x.shape
    for i in nb.prange(nr):
        fine = np.zeros(_LEVELS, np.int32)
        coarse = np.zeros(_LEVELS // _FINE, np.int32)
        buf = np.empty((2 * hw + 1) ** 2)
        r0, r1 = max(0, i - hw), min(nr - 1, i + hw)
        g0, g1 = max(0, i - hg), min(nr - 1, i + hg)
        n = 0
        cb = 0  # coarse bin of the previous median and the count of cells below it
        below = 0
        for dc in range(-hw, hw + 1):
            c = _col(0, dc, na, wrap)
            if c >= 0:
                dn, db = _update(fine, coarse, levt, c, r0, r1, 1, cb)
                n += dn
        for dc in range(-hg, hg + 1):
            c = _col(0, dc, na, wrap)
            if c >= 0:
                dn, db = _update(fine, coarse, levt, c, g0, g1, -1, cb)
                n += dn
        for j in range(na):
            if j > 0:
                c = _col(j, -hw - 1, na, wrap)
                if c >= 0:
                    dn, db = _update(fine, coarse, levt, c, r0, r1, -1, cb)
                    n += dn
                    below += db
                c = _col(j, hw, na, wrap)
                if c >= 0:
                    dn, db = _update(fine, coarse, levt, c, r0, r1, 1, cb)
                    n += dn
                    below += db
                c = _col(j, -hg - 1, na, wrap)
                if c >= 0:
                    dn, db = _update(fine, coarse, levt, c, g0, g1, 1, cb)
                    n += dn
                    below += db
                c = _col(j, hg, na, wrap)
                if c >= 0:
                    dn, db = _update(fine, coarse, levt, c, g0, g1, -1, cb)
                    n += dn
                    below += db
            if n == 0:
                out[i, j] = np.nan
                continue
            k = n // 2
            # move the coarse bin from the previous median's (Huang's incremental search)
            while below > k:
                cb -= 1
                below -= coarse[cb]
            while below + coarse[cb] <= k:
                below += coarse[cb]
                cb += 1
            cum = below
            b = cb * _FINE
            while cum + fine[b] <= k:
                cum += fine[b]
                b += 1
            need = k - cum
            if starts[b + 1] - starts[b] <= 4 * (2 * hw + 1) ** 2:
                # the level's pixels in ascending value: the need-th one inside the ring is the median
                # (branch-free: no early exit, the hit is selected arithmetically)
                seen = 0
                val = np.nan
                for m in range(starts[b], starts[b + 1]):
                    dr = abs(rows[m] - i)
                    dc = abs(cols[m] - j)
                    if wrap:
                        dc = min(dc, na - dc)
                    inring = (dr <= hw) & (dc <= hw) & ((dr > hg) | (dc > hg)) & mvalid[m]
                    val = mval[m] if (inring & (seen == need)) else val
                    seen += inring
                out[i, j] = val
            else:
                # crowded level (only with many equal values): collect the window's cells of it and select
                nbuf = 0
                for ri in range(r0, r1 + 1):
                    for dc in range(-hw, hw + 1):
                        c = _col(j, dc, na, wrap)
                        if c < 0 or (abs(ri - i) <= hg and abs(dc) <= hg):
                            continue
                        if levt[c, ri] == b:
                            buf[nbuf] = x[ri, c]
                            nbuf += 1
                out[i, j] = np.sort(buf[:nbuf])[need]


@nb.njit(cache=True)
def _levels(order, xf, okf, nr, na):
    """Equal-population levels of the global rank ``order`` (one pass instead of ~10 numpy calls).

    Returns ``levt`` (azimuth, range) int32 level per cell (-1 where invalid), the cells' rows,
    columns, values and validity in ascending value order, and each level's start in that order.
    """
    size = order.size
    levt = np.empty((na, nr), np.int32)
    rows = np.empty(size, np.int64)
    cols = np.empty(size, np.int64)
    mval = np.empty(size)
    mvalid = np.empty(size, np.bool_)
    starts = np.zeros(_LEVELS + 1, np.int64)
    for m in range(size):
        p = order[m]
        q = (m * _LEVELS) // size
        r = p // na
        c = p - r * na
        rows[m] = r
        cols[m] = c
        mval[m] = xf[p]
        mvalid[m] = okf[p]
        levt[c, r] = q if okf[p] else -1
        starts[q + 1] += 1
    for q in range(_LEVELS):
        starts[q + 1] += starts[q]
    return levt, rows, cols, mval, mvalid, starts


def clutter_map(power: np.ndarray, *, window: int = 17, guard: int = 7, wrap: bool = False,
                valid: np.ndarray | None = None, method: CfarMethod = "fast") -> np.ndarray:
    """Median of the training cells around every cell (OS-CFAR clutter), same units as ``power``.

    Parameters
    ----------
    power : ndarray (range, azimuth), float, >= 0
        Power map (e.g. ``|sigma|^2``).
    window, guard : int
        Odd sizes of the training window and of the guard block (which holds
        the cell under test).
    wrap : bool
        Periodic azimuth (last axis).
    valid : ndarray (range, azimuth) bool, optional
        Cells allowed as training cells; invalid cells get NaN clutter.
    method : {"fast", "exact"}

    Returns
    -------
    ndarray (range, azimuth) float64
        NaN where no training cell exists.

    Examples
    --------
    >>> img = np.arange(25.0).reshape(5, 5)
    >>> float(clutter_map(img, window=3, guard=1)[2, 2])   # ring 6,7,8,11,13,16,17,18 -> rank 4
    13.0
    """
    x = np.asarray(power, float)
    _check(x, window, guard, wrap, method)
    ok = np.isfinite(x) if valid is None else (np.asarray(valid, bool) & np.isfinite(x))
    x = np.where(ok, x, 0.0)
    hw, hg = window // 2, guard // 2
    if method == "exact":
        out = _clutter_exact(x, ok, hw, hg, wrap)
    else:
        order = np.argsort(x, axis=None)
        levt, rows, cols, mval, mvalid, starts = _levels(order, x.ravel(), ok.ravel(), x.shape[0], x.shape[1])
        out = np.empty(x.shape)
        _clutter_fast(x, levt, rows, cols, mval, mvalid, starts, hw, hg, bool(wrap), out)
    out[~ok] = np.nan
    return out


def _clutter_exact(x: np.ndarray, ok: np.ndarray, hw: int, hg: int, wrap: bool) -> np.ndarray:
    """Obviously-correct twin: pad, gather every training cell, sort, take rank n // 2."""
    xm = np.where(ok, x, np.nan)
    mode = "wrap" if wrap else "constant"
    padded = np.pad(xm, ((hw, hw), (0, 0)), constant_values=np.nan)
    padded = np.pad(padded, ((0, 0), (hw, hw)), mode=mode, **({} if wrap else {"constant_values": np.nan}))
    win = sliding_window_view(padded, (2 * hw + 1, 2 * hw + 1))  # (nr, na, w, w)
    ring = np.ones((2 * hw + 1, 2 * hw + 1), bool)
    ring[hw - hg:hw + hg + 1, hw - hg:hw + hg + 1] = False
    cells = np.sort(win[:, :, ring], axis=-1)  # NaN sort last
    n = np.sum(np.isfinite(cells), axis=-1)
    idx = np.minimum(n // 2, cells.shape[-1] - 1)
    med = np.take_along_axis(cells, idx[..., None], axis=-1)[..., 0]
    return np.where(n > 0, med, np.nan)


def tcr_map(power: np.ndarray, clutter: np.ndarray, *, scale: Scale = "linear") -> np.ndarray:
    """Target-to-clutter ratio ``power / clutter`` (``10 log10`` of it for ``scale="db"``); NaN stays NaN."""
    if scale not in SCALES:
        raise ValueError(f"scale {scale!r} is not known; valid scales: {', '.join(SCALES)}")
    x = np.asarray(power, float)
    top = np.nanmax(x) if np.isfinite(x).any() else 0.0
    floor = _FLOOR * top if top > 0 else np.finfo(float).tiny
    with np.errstate(invalid="ignore"):
        tcr = x / np.maximum(clutter, floor)
    if scale == "db":
        with np.errstate(divide="ignore"):
            tcr = 10 * np.log10(tcr)
    return tcr


def threshold_mask(tcr: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    """Cells with ``tcr >= threshold * max(tcr)`` (NaN never passes; nothing passes if max <= 0)."""
    if not np.isfinite(tcr).any():
        return np.zeros(tcr.shape, bool)
    top = np.nanmax(np.where(np.isinf(tcr) & (tcr < 0), np.nan, tcr))
    if not np.isfinite(top) or top <= 0:
        return np.zeros(tcr.shape, bool)
    with np.errstate(invalid="ignore"):
        return np.nan_to_num(tcr, nan=-np.inf) >= threshold * top


def peaks(tcr: np.ndarray, mask: np.ndarray, *, wrap: bool = False) -> list[tuple[int, int, float]]:
    """One peak per 8-connected region of ``mask`` (regions joined across the azimuth seam with ``wrap``).

    Returns ``(range_index, azimuth_index, tcr)`` of each region's maximum,
    strongest first.

    Examples
    --------
    >>> t = np.zeros((3, 6)); t[1, 0] = 2; t[1, 5] = 3; t[1, 2] = 1
    >>> peaks(t, t > 0, wrap=True)
    [(1, 5, 3.0), (1, 2, 1.0)]
    """
    lab, n = ndimage.label(mask, structure=np.ones((3, 3), bool))
    if n == 0:
        return []
    parent = np.arange(n + 1)

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    if wrap:
        nr = lab.shape[0]
        for i in range(nr):
            a = lab[i, -1]
            if not a:
                continue
            for di in (-1, 0, 1):
                if 0 <= i + di < nr and lab[i + di, 0]:
                    parent[find(lab[i + di, 0])] = find(a)
    roots = np.array([find(v) for v in range(n + 1)])
    lab = roots[lab]
    vals = np.where(mask, np.nan_to_num(tcr, nan=-np.inf), -np.inf)
    best: dict[int, tuple[int, int, float]] = {}
    for flat in np.flatnonzero(mask):
        i, j = divmod(int(flat), mask.shape[1])
        key = int(lab[i, j])
        v = float(vals[i, j])
        if key not in best or v > best[key][2]:
            best[key] = (i, j, v)
    return sorted(best.values(), key=lambda p: -p[2])


def os_cfar(image: xr.DataArray, *, window: int = 17, guard: int = 7, threshold: float = 0.5,
            scale: Scale = "linear", wrap: bool = False, valid: xr.DataArray | np.ndarray | None = None,
            method: CfarMethod = "fast") -> xr.Dataset:
    """OS-CFAR of a power map (Hydra section 4.3.1).

    Parameters
    ----------
    image : DataArray (range, azimuth), float
        Power ``|sigma|^2`` (any linear power unit).
    window, guard, threshold, scale, wrap, valid, method
        See the module docstring and :func:`clutter_map`.

    Returns
    -------
    Dataset with ``clutter`` (units of ``image``), ``tcr`` (1 or dB) and
    ``detected`` (bool) on the image's dims and coords.

    Examples
    --------
    >>> img = xr.DataArray(np.ones((20, 20)), dims=("range", "azimuth"))
    >>> img[10, 10] = 100.0
    >>> out = os_cfar(img)
    >>> int(out.detected.sum()), float(out.tcr.max())
    (1, 100.0)
    """
    v = None if valid is None else np.asarray(valid, bool)
    x = np.asarray(image.values, float)
    clutter = clutter_map(x, window=window, guard=guard, wrap=wrap, valid=v, method=method)
    tcr = tcr_map(x, clutter, scale=scale)
    det = threshold_mask(tcr, threshold)
    units = image.attrs.get("units", "1")
    return xr.Dataset(
        {
            "clutter": (image.dims, clutter, {"units": units, "long_name": "OS-CFAR clutter (median of training cells)"}),
            "tcr": (image.dims, tcr, {"units": "dB" if scale == "db" else "1", "long_name": "target-to-clutter ratio"}),
            "detected": (image.dims, det, {"units": "1", "long_name": f"TCR >= {threshold} x max TCR"}),
        },
        coords=image.coords,
    )


__all__ = ["clutter_map", "os_cfar", "peaks", "tcr_map", "threshold_mask"]
