"""Per-algorithm scoring of detections against truth: the rows of the ``metrics`` table.

Each function returns plain dicts ``{variant, metric, value, unit, target_id}``;
the flow adds the identity columns.  Set-level metrics use ``target_id = "all"``.

* Hydra (paper section 5): ``localization_error`` per target = the minimum
  distance from the target to the detections of order <= the variant's order
  (the paper's metric), plus ``detections``, ``precision_0p3``, ``recall_0p3``
  because a minimum distance alone rewards false alarms.  The ``baseline``
  variant is scored on its own detections.  Every target gets its own row
  (``target_id`` = its truth id); analyses select the ``beyond_fov`` ones through
  the truth stored with the experiment (see ``flows/reproduce.py``).
* MPL (TTW paper eq. 8): ``chamfer`` between the estimated people and the true
  positions, ``localization_error`` per person (the nearest detection),
  ``detections`` (the person count) and precision/recall at 0.3 m.
* MULDAR: ``chamfer_sq`` (m^2, the MULDAR definition) and ``chamfer`` (m)
  between the point cloud and the truth outlines sampled every 1 cm.
"""

from __future__ import annotations

import numpy as np

from radarflow.ops.detections import AlgorithmResult, Detection
from radarflow.ops.metrics import chamfer, chamfer_sq, localization_error, outline_points, precision_recall, targets


def _xy(dets: list[Detection]) -> np.ndarray:
    return np.array([[d.x_m, d.y_m] for d in dets], float).reshape(-1, 2)


def _row(variant: str, metric: str, value: float, unit: str, target_id: str = "all") -> dict:
    return {"variant": variant, "metric": metric, "value": float(value), "unit": unit, "target_id": target_id}


def _set_metrics(variant: str, det_xy: np.ndarray, tgt: list[dict]) -> list[dict]:
    sets = [outline_points(o) for o in tgt]
    prec, rec = precision_recall(sets, det_xy, radius_m=0.3)
    return [
        _row(variant, "detections", len(det_xy), "1"),
        _row(variant, "precision_0p3", prec, "1"),
        _row(variant, "recall_0p3", rec, "1"),
    ]


def score_hydra(result: AlgorithmResult, truth_objects: list[dict], variants: list[str]) -> list[dict]:
    """Metrics rows per Hydra variant: :func:`radarflow.ops.hydra.hydra_metrics` with ``target_id = "all"``
    for the set-level rows."""
    from radarflow.ops.hydra import hydra_metrics

    rows = hydra_metrics(result, truth_objects)
    return [{**r, "target_id": r["target_id"] or "all"} for r in rows if r["variant"] in variants]


def score_point_sets(result: AlgorithmResult, truth_objects: list[dict], variants: list[str], *, squared: bool,
                     per_target: bool = False) -> list[dict]:
    """Chamfer metrics (MPL: ``chamfer``; MULDAR: ``chamfer_sq`` and ``chamfer``) per variant.

    ``per_target`` (MPL) adds SPEC's ``localization_error`` per target: the distance from the
    person to the nearest detection of the variant (``inf`` when there is none).
    """
    tgt = targets(truth_objects)
    truth_xy = np.concatenate([outline_points(o) for o in tgt]) if tgt else np.zeros((0, 2))
    rows: list[dict] = []
    for variant in variants:
        xy = _xy(result.by_variant(variant))
        if squared:
            rows.append(_row(variant, "chamfer_sq", chamfer_sq(xy, truth_xy), "m2"))
        rows.append(_row(variant, "chamfer", chamfer(xy, truth_xy), "m"))
        if per_target:
            rows += [_row(variant, "localization_error", localization_error(outline_points(o), xy), "m", str(o.get("id")))
                     for o in tgt]
        rows += _set_metrics(variant, xy, tgt)
    return rows
