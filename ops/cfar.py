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

``method="fast"`` is a numba sliding histogram over the cells' global ranks
(Huang's sliding window with Perreault-Hebert's two-level search): every cell
is replaced by its rank in the sorted map, so each rank is held by exactly one
cell and the histogram is a bitset of 64-bit words.  Per step the four changed
window/guard column segments toggle their bits (2 x 17 + 2 x 7 cells); the
median's super block (256 ranks = 4 words, counted by popcount) moves
incrementally from the previous cell's (Huang), the word is found by popcount
and the bit by clearing lower set bits.  The median's rank indexes the sorted
values, so ``method="fast"`` returns exactly the clutter of ``method="exact"``
(a gather-and-sort over every cell), not a quantised approximation.  Why by
hand: ``scipy.ndimage.rank_filter`` shares no work between neighbouring cells
(190-300 ms on a 200 x 360 map here), and skimage's rank filters need a
uint8/uint16 image, which would quantise the clutter.  The ranks come from a
stable LSD radix sort of the cells' bit patterns (:func:`_radix_sort_high`),
also by hand: ``numpy.sort`` of the 72 000 int64 keys took 4.4-4.8 ms here
(2026-12-21), a third of the 10 ms budget, the radix sort 1.0-1.2 ms.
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
_SUP = 8  # log2 of the ranks per super block (4 words of 64 bits)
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
def _popcount(x):
    x = x - ((x >> np.uint64(1)) & np.uint64(0x5555555555555555))
    x = (x & np.uint64(0x3333333333333333)) + ((x >> np.uint64(2)) & np.uint64(0x3333333333333333))
    x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return np.int64((x * np.uint64(0x0101010101010101)) >> np.uint64(56))


@nb.njit(inline="always")
def _toggle(bits, rank, c, lo, hi, below_rank, sign, nvalid):
    """Add (sign=1) or remove the cells ``rank[c, lo:hi + 1]`` of one column segment.

    A rank is held by exactly one cell, so XOR sets or clears its bit.  Returns
    the signed change in cells ranked below ``below_rank`` and in invalid cells
    (ranks >= ``nvalid``: invalid cells sort after every valid one; 0 when ``nvalid``
    is None, i.e. every cell is valid).
    """
    below = 0
    bad = 0
    for t in range(lo, hi + 1):
        r = np.int64(rank[c, t])
        bits[r >> 6] ^= np.uint64(1) << np.uint64(r & 63)
        below += r < below_rank
        if nvalid is not None:  # None (every cell valid): numba prunes the count at compile time
            bad += r >= nvalid
    return sign * below, sign * bad


@nb.njit(inline="always")
def _swap(bits, rank, co, ci, lo, hi, below_rank, nvalid):
    """Remove the column segment ``rank[co, lo:hi + 1]`` and add ``rank[ci, lo:hi + 1]``, as :func:`_toggle`.

    One loop over both columns (``-1``: that side lies outside the map) gives
    the CPU two independent read-modify-writes per iteration.  With the
    256-rank super blocks: 4-10 % less CPU time and 8-13 % less wall time than
    two :func:`_toggle` loops and 512-rank blocks, timed interleaved here (2026-12-21).
    """
    below = 0
    bad = 0
    if co >= 0 and ci >= 0:
        for t in range(lo, hi + 1):
            ro = np.int64(rank[co, t])
            ri = np.int64(rank[ci, t])
            bits[ro >> 6] ^= np.uint64(1) << np.uint64(ro & 63)
            bits[ri >> 6] ^= np.uint64(1) << np.uint64(ri & 63)
            below += (ri < below_rank) - (ro < below_rank)
            if nvalid is not None:
                bad += (ri >= nvalid) - (ro >= nvalid)
        return below, bad
    if co >= 0:
        return _toggle(bits, rank, co, lo, hi, below_rank, -1, nvalid)
    if ci >= 0:
        return _toggle(bits, rank, ci, lo, hi, below_rank, 1, nvalid)
    return 0, 0


@nb.njit(inline="always")
def _supcount(bits, cs):
    """Window cells in super block ``cs`` (popcount of its words)."""
    n = 0
    w0 = cs << (_SUP - 6)
    for w in range(w0, w0 + (1 << (_SUP - 6))):
        n += _popcount(bits[w])
    return n


@nb.njit(inline="always")
def _ncols(j, h, na, wrap):
    """Columns of [j - h, j + h] inside the map."""
    if wrap:
        return 2 * h + 1
    return min(na - 1, j + h) - max(0, j - h) + 1


@nb.njit(parallel=True, cache=True)
def _clutter_fast(rank, vals, nvalid, hw, hg, wrap, nwords, out):
    """Sliding rank-bitset median along azimuth; ``rank`` is (azimuth, range) int32."""
    nr, na = out.shape
    for i in nb.prange(nr):
        bits = np.zeros(nwords, np.uint64)
        r0, r1 = max(0, i - hw), min(nr - 1, i + hw)
        g0, g1 = max(0, i - hg), min(nr - 1, i + hg)
        cs = 0     # super block of the previous median
        below = 0  # window cells ranked below super block cs
        bad = 0    # invalid cells in the window
        for dc in range(-hw, hw + 1):
            c = _col(0, dc, na, wrap)
            if c >= 0:
                bad += _toggle(bits, rank, c, r0, r1, 0, 1, nvalid)[1]
        for dc in range(-hg, hg + 1):
            c = _col(0, dc, na, wrap)
            if c >= 0:
                bad += _toggle(bits, rank, c, g0, g1, 0, -1, nvalid)[1]
        for j in range(na):
            if j > 0:
                lim = cs << _SUP
                # column j-hw-1 leaves the window, j+hw enters it
                d0, d1 = _swap(bits, rank, _col(j, -hw - 1, na, wrap), _col(j, hw, na, wrap), r0, r1, lim, nvalid)
                below += d0
                bad += d1
                # column j+hg enters the guard (no longer training), j-hg-1 leaves it (training again)
                d0, d1 = _swap(bits, rank, _col(j, hg, na, wrap), _col(j, -hg - 1, na, wrap), g0, g1, lim, nvalid)
                below += d0
                bad += d1
            n = (r1 - r0 + 1) * _ncols(j, hw, na, wrap) - (g1 - g0 + 1) * _ncols(j, hg, na, wrap) - bad
            if n == 0:
                out[i, j] = np.nan
                continue
            k = n // 2
            # move the super block from the previous median's (Huang's incremental search);
            # invalid ranks lie above every valid one, so the search never reaches them
            while below > k:
                cs -= 1
                below -= _supcount(bits, cs)
            sc = _supcount(bits, cs)
            while below + sc <= k:
                below += sc
                cs += 1
                sc = _supcount(bits, cs)
            cum = below
            w = cs << (_SUP - 6)
            pc = _popcount(bits[w])
            while cum + pc <= k:
                cum += pc
                w += 1
                pc = _popcount(bits[w])
            word = bits[w]
            for _ in range(k - cum):
                word &= word - np.uint64(1)  # clear the lower set bits
            out[i, j] = vals[(w << 6) + _popcount((word & (~word + np.uint64(1))) - np.uint64(1))]


@nb.njit(cache=True)
def _ranks(keys, xf, nr, na, ibits):
    """Rank table (azimuth, range) int32 and the values in rank order, from the sorted ``keys``.

    ``keys`` are the cells' float64 bit patterns with the low ``ibits`` bits
    replaced by the flat index, sorted; an insertion pass restores the exact
    value order among cells whose truncated patterns tie.
    """
    size = keys.size
    mask = (np.int64(1) << ibits) - 1
    order = np.empty(size, np.int64)
    for m in range(size):
        order[m] = keys[m] & mask
    for m in range(1, size):
        p = order[m]
        v = xf[p]
        t = m - 1
        while t >= 0 and xf[order[t]] > v:
            order[t + 1] = order[t]
            t -= 1
        order[t + 1] = p
    rank = np.empty((na, nr), np.int32)
    vals = np.empty(size)
    for m in range(size):
        p = order[m]
        r = p // na
        rank[p - r * na, r] = m
        vals[m] = xf[p]
    return rank, vals


@nb.njit(cache=True)
def _keys(xf, okf, ibits):
    """Sort keys: each value's float64 bit pattern made monotone as int64 (negative values
    have their magnitude bits flipped; -0.0 -> +0.0; invalid cells -> +inf, after every
    valid value), with the low ``ibits`` bits replaced by the flat index.
    Returns (keys, number of valid cells)."""
    low = (np.int64(1) << ibits) - 1
    flip = np.int64(0x7FFFFFFFFFFFFFFF)
    keys = np.empty(xf.size, np.int64)
    nvalid = 0
    for m in range(xf.size):
        v = xf[m] + 0.0 if okf[m] else np.inf
        nvalid += okf[m]
        b = np.int64(np.float64(v).view(np.int64))
        if b < 0:
            b ^= flip
        keys[m] = (b & ~low) | m
    return keys, nvalid


@nb.njit(cache=True)
def _radix_sort_high(keys, lowbits):
    """``np.sort(keys)`` for int64 ``keys`` whose low ``lowbits`` bits increase with the position.

    A stable LSD radix sort on the bits above ``lowbits`` only (at most 12 bits
    a pass, passes whose digit every key shares skipped): the keys of
    :func:`_keys` hold the flat index in their low bits and come in index
    order, so stability orders the ties of the high bits exactly as a full
    sort would.  Signed order is kept by flipping the sign bit (as unsigned).
    """
    n = keys.size
    nbits = 64 - lowbits
    npass = (nbits + 11) // 12
    width = (nbits + npass - 1) // npass
    mask = (np.uint64(1) << np.uint64(width)) - np.uint64(1)
    sign = np.uint64(1) << np.uint64(63)
    a = np.empty(n, np.uint64)
    cnt = np.zeros((npass, (1 << width) + 1), np.int64)
    for m in range(n):  # one read: the digit histograms of every pass
        u = np.uint64(keys[m]) ^ sign
        a[m] = u
        for p in range(npass):
            cnt[p, np.int64((u >> np.uint64(lowbits + p * width)) & mask) + 1] += 1
    b = np.empty_like(a)
    for p in range(npass):
        c = cnt[p]
        if c.max() == n:
            continue
        for t in range(1, c.size):
            c[t] += c[t - 1]
        s = np.uint64(lowbits + p * width)
        for m in range(n):
            d = np.int64((a[m] >> s) & mask)
            b[c[d]] = a[m]
            c[d] += 1
        a, b = b, a
    out = np.empty(n, np.int64)
    for m in range(n):
        out[m] = np.int64(a[m] ^ sign)
    return out


def _clutter_ranked(x: np.ndarray, ok: np.ndarray, hw: int, hg: int, wrap: bool) -> np.ndarray:
    """Global ranks (a radix sort of bit patterns + index), then the sliding bitset median."""
    size = x.size
    ibits = max(1, int(size - 1).bit_length())
    keys, nvalid = _keys(x.ravel(), ok.ravel(), ibits)
    keys = _radix_sort_high(keys, ibits)
    rank, vals = _ranks(keys, np.where(ok, x, np.inf).ravel(), x.shape[0], x.shape[1], ibits)
    nwords = ((size >> _SUP) + 2) << (_SUP - 6)  # whole super blocks, one spare past the last rank
    out = np.empty(x.shape)
    _clutter_fast(rank, vals, None if nvalid == size else nvalid, hw, hg, wrap, nwords, out)
    return out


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
        out = _clutter_ranked(x, ok, hw, hg, bool(wrap))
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


def threshold_mask(tcr: np.ndarray, threshold: float = 0.5, *, top: float | None = None) -> np.ndarray:
    """Cells with ``tcr >= threshold * max(tcr)`` (NaN never passes; nothing passes if max <= 0).

    ``top`` replaces ``max(tcr)`` as the reference, e.g. the maximum over several maps.
    """
    if not np.isfinite(tcr).any():
        return np.zeros(tcr.shape, bool)
    if top is None:
        top = np.nanmax(np.where(np.isinf(tcr) & (tcr < 0), np.nan, tcr))
    if not np.isfinite(top) or top <= 0:
        return np.zeros(tcr.shape, bool)
    with np.errstate(invalid="ignore"):
        return np.nan_to_num(tcr, nan=-np.inf) >= threshold * top


def peaks(tcr: np.ndarray, mask: np.ndarray, *, wrap: bool = False,
          at: np.ndarray | None = None) -> list[tuple[int, int, float]]:
    """One peak per 8-connected region of ``mask`` (regions joined across the azimuth seam with ``wrap``).

    Returns ``(range_index, azimuth_index, tcr)`` of each region's maximum,
    strongest first.  With ``at`` (an image of the same shape, e.g. the power), the indices are those of
    the region's largest ``at`` and the value is still the region's largest TCR.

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
    if at is not None:
        where = np.where(mask, np.nan_to_num(np.asarray(at, float), nan=-np.inf), -np.inf)
        loc: dict[int, tuple[int, int]] = {}
        for flat in np.flatnonzero(mask):
            i, j = divmod(int(flat), mask.shape[1])
            key = int(lab[i, j])
            if key not in loc or where[i, j] > where[loc[key]]:
                loc[key] = (i, j)
        best = {k: (*loc[k], v[2]) for k, v in best.items()}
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
