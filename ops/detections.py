"""What every algorithm op returns: detections in the global frame plus derived maps."""

from __future__ import annotations

from dataclasses import dataclass, field

import xarray as xr


@dataclass(frozen=True)
class Detection:
    """One detected point, global frame (SPEC section 4 ``detections`` columns).

    ``variant`` names the method/baseline/stage (e.g. ``double-bounce``, ``mpl``,
    ``mono``); ``order`` is the bounce order for Hydra (1, 2, 3) and None otherwise.
    """

    variant: str
    x_m: float
    y_m: float
    score: float
    score_unit: str
    order: int | None = None


@dataclass
class AlgorithmResult:
    """Detections plus derived maps (``maps`` is written to the store under products/)."""

    detections: list[Detection]
    maps: xr.Dataset
    extra: dict = field(default_factory=dict)

    def by_variant(self, variant: str) -> list[Detection]:
        return [d for d in self.detections if d.variant == variant]
