"""Scoring against ground truth (SPEC section 4 ``metrics``).

Truth objects come from the manifest's ``truth`` (global frame).  Extended
objects (polylines, planes, circles) are compared as point clouds sampled
every 1 cm along their outline (SPEC section 2).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

TRUTH_STEP_M = 0.01


def outline_points(obj: dict, *, step_m: float = TRUTH_STEP_M) -> np.ndarray:
    """Points ``(n, 2)`` representing one truth object in the global frame.

    Point-like kinds give their centre; ``circle`` its circumference; objects
    with ``points`` the polyline through them, sampled every ``step_m``.

    Examples
    --------
    >>> outline_points({"kind": "plane", "points": [[0, 0], [0.1, 0]]}).shape
    (11, 2)
    """
    if obj.get("points"):
        verts = np.asarray(obj["points"], float)
        segs = []
        for a, b in zip(verts[:-1], verts[1:]):
            n = max(int(np.ceil(np.linalg.norm(b - a) / step_m)), 1)
            t = np.arange(n)[:, None] / n
            segs.append(a + t * (b - a))
        segs.append(verts[-1:])
        return np.concatenate(segs)
    centre = np.array([obj["x"], obj["y"]], float)
    if obj.get("kind") == "circle" and obj.get("radius"):
        r = float(obj["radius"])
        n = max(int(np.ceil(2 * np.pi * r / step_m)), 8)
        a = np.arange(n) * 2 * np.pi / n
        return centre + r * np.stack([np.cos(a), np.sin(a)], -1)
    return centre[None]


def targets(objects: list[dict], *, beyond_fov: bool | None = None) -> list[dict]:
    """The scored objects (``role == target``), optionally only (not) beyond the FoV."""
    out = [o for o in objects if o.get("role", "target") == "target"]
    if beyond_fov is not None:
        out = [o for o in out if bool(o.get("beyond_fov", False)) == beyond_fov]
    return out


def localization_error(target_xy: np.ndarray, detections_xy: np.ndarray) -> float:
    """Minimum distance (m) from a target (``(2,)`` or outline ``(n, 2)``) to the detection set.

    Returns ``inf`` when there are no detections.

    Examples
    --------
    >>> localization_error(np.array([0.0, 1.0]), np.array([[0.0, 1.5], [3.0, 3.0]]))
    0.5
    """
    det = np.asarray(detections_xy, float).reshape(-1, 2)
    if len(det) == 0:
        return float("inf")
    tgt = np.asarray(target_xy, float).reshape(-1, 2)
    d, _ = cKDTree(det).query(tgt)
    return float(np.min(d))


def chamfer(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric Chamfer distance (m), the TTW paper's eq. 8.

    ``(1/2) [ mean_a min_b |a - b| + mean_b min_a |a - b| ]``: the average of the
    two directed mean nearest-neighbour distances.  ``inf`` if either set is empty.

    Examples
    --------
    >>> chamfer(np.array([[0.0, 0.0]]), np.array([[0.0, 1.0], [0.0, 0.0]]))
    0.25
    """
    a = np.asarray(a, float).reshape(-1, 2)
    b = np.asarray(b, float).reshape(-1, 2)
    if len(a) == 0 or len(b) == 0:
        return float("inf")
    dab, _ = cKDTree(b).query(a)
    dba, _ = cKDTree(a).query(b)
    return float(0.5 * (dab.mean() + dba.mean()))


def chamfer_sq(a: np.ndarray, b: np.ndarray) -> float:
    """Squared Chamfer distance (m^2), the MULDAR paper's definition.

    ``mean_a min_b |a - b|^2 + mean_b min_a |a - b|^2`` (sum of the two directed
    mean squared nearest-neighbour distances, as in the public MulDar
    ``eval/chamfer.py``).
    """
    a = np.asarray(a, float).reshape(-1, 2)
    b = np.asarray(b, float).reshape(-1, 2)
    if len(a) == 0 or len(b) == 0:
        return float("inf")
    dab, _ = cKDTree(b).query(a)
    dba, _ = cKDTree(a).query(b)
    return float((dab**2).mean() + (dba**2).mean())


def precision_recall(
    target_sets: list[np.ndarray], detections_xy: np.ndarray, *, radius_m: float = 0.3,
    unscored_sets: list[np.ndarray] | None = None,
) -> tuple[float, float]:
    """Precision and recall within ``radius_m`` of a target.

    A detection is a true positive when it lies within ``radius_m`` of any
    target's outline; a target is recalled when any detection lies within
    ``radius_m`` of it.  Precision is NaN with no detections.

    ``unscored_sets`` are the outlines of the truth objects that SPEC section 2
    marks "not scored" (``role`` ``reflector`` or ``clutter``): a detection
    within ``radius_m`` of one of them, and of no target, is a correct
    detection of a real object that is not under test, so it is neither a true
    nor a false positive and is left out of precision's denominator (the
    radarflow reading of "not scored"; without ``unscored_sets`` every
    non-target detection is a false alarm).

    Examples
    --------
    >>> tgt, refl = [np.array([[0.0, 2.0]])], [np.array([[0.0, 4.0]])]
    >>> dets = np.array([[0.0, 2.1], [0.0, 4.1], [3.0, 3.0]])
    >>> precision_recall(tgt, dets)
    (0.3333333333333333, 1.0)
    >>> precision_recall(tgt, dets, unscored_sets=refl)
    (0.5, 1.0)
    """
    det = np.asarray(detections_xy, float).reshape(-1, 2)
    if not target_sets:
        return (float("nan"), float("nan"))
    if len(det) == 0:
        return (float("nan"), 0.0)
    allpts = np.concatenate([np.asarray(t, float).reshape(-1, 2) for t in target_sets])
    d_det, _ = cKDTree(allpts).query(det)
    tree = cKDTree(det)
    recalled = [float(np.min(tree.query(np.asarray(t, float).reshape(-1, 2))[0])) <= radius_m for t in target_sets]
    hit = d_det <= radius_m
    counted = np.ones(len(det), bool)
    if unscored_sets:
        other = np.concatenate([np.asarray(t, float).reshape(-1, 2) for t in unscored_sets])
        d_other, _ = cKDTree(other).query(det)
        counted = hit | (d_other > radius_m)
    precision = float(np.sum(hit) / np.sum(counted)) if counted.any() else float("nan")
    return precision, float(np.mean(recalled))
