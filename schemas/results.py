"""SPEC section 4: the ``detections`` and ``metrics`` Parquet tables and the run key."""

from __future__ import annotations

import hashlib
import json
import re
from typing import Any

import pyarrow as pa

SWEEP_ID_RE = re.compile(r"^[a-z][a-z0-9_-]*$")
ALGORITHMS = ("hydra", "mpl", "muldar")
VARIANTS = {
    "hydra": ("single-bounce", "double-bounce", "triple-bounce", "baseline"),
    "mpl": ("mpl", "sigma-superposition", "mpl-beam"),
    "muldar": ("muldar", "mono", "multi"),
}
METRICS = (
    "localization_error",
    "chamfer",
    "chamfer_sq",
    "detections",
    "precision_0p3",
    "recall_0p3",
    "seconds",
)

DETECTIONS = pa.schema(
    [
        ("experiment", pa.string()),
        ("trial", pa.string()),
        ("radar", pa.string()),
        ("pose", pa.int64()),
        ("orientation_deg", pa.float64()),
        ("algorithm", pa.string()),
        ("variant", pa.string()),
        ("order", pa.int64()),
        ("x_m", pa.float64()),
        ("y_m", pa.float64()),
        ("score", pa.float64()),
        ("score_unit", pa.string()),
        ("run_key", pa.string()),
        ("sweep_id", pa.string()),
        ("data_version", pa.string()),
        ("code_version", pa.string()),
        ("created_utc", pa.timestamp("us", tz="UTC")),
    ]
)

METRICS_TABLE = pa.schema(
    [
        ("experiment", pa.string()),
        ("trial", pa.string()),
        ("algorithm", pa.string()),
        ("variant", pa.string()),
        ("metric", pa.string()),
        ("value", pa.float64()),
        ("unit", pa.string()),
        ("target_id", pa.string()),
        ("run_key", pa.string()),
        ("sweep_id", pa.string()),
        ("params_json", pa.string()),
        ("code_version", pa.string()),
        ("data_version", pa.string()),
        ("created_utc", pa.timestamp("us", tz="UTC")),
    ]
)

TABLES = {"detections": DETECTIONS, "metrics": METRICS_TABLE}
PARTITIONS = ("sweep_id", "algorithm")


def canonical_json(obj: Any) -> str:
    """Sorted-key, compact JSON: the form the run key hashes."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=_jsonable)


def _jsonable(o: Any) -> Any:
    try:
        import numpy as np

        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
    except ImportError:  # pragma: no cover
        pass
    if isinstance(o, tuple):
        return list(o)
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


def run_key(
    *,
    experiment: str,
    trial: str | None,
    radar: str | None,
    pose: int | None,
    orientation_deg: float | None,
    data_version: str,
    algorithm: str,
    variant: str,
    params: dict,
    code_version: str,
) -> str:
    """First 16 hex digits of sha256 over the canonical JSON of the run identity (SPEC section 4).

    Examples
    --------
    >>> k = run_key(experiment="e", trial="t", radar=None, pose=None, orientation_deg=None,
    ...             data_version="d", algorithm="mpl", variant="mpl", params={"a": 1}, code_version="0")
    >>> len(k)
    16
    """
    ident = {
        "experiment": experiment,
        "trial": trial,
        "radar": radar,
        "pose": pose,
        "orientation_deg": orientation_deg,
        "data_version": data_version,
        "algorithm": algorithm,
        "variant": variant,
        "params": params,
        "code_version": code_version,
    }
    return hashlib.sha256(canonical_json(ident).encode()).hexdigest()[:16]
