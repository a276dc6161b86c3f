"""``reproduce hydra``'s Fig. 17 rows: the paper's double-bounce-only figure and the all-orders one, kept apart."""

from __future__ import annotations

import pytest

from radarflow.flows.reproduce import fig17_rows


def test_fig17_rows_keep_double_and_triple_bounce_apart():
    keys = {"hydra-fig17-a": ("count", 1, 40.0), "hydra-fig17-b": ("count", 4, 40.0), "hydra-fig17-c": ("sweep", 4, 10.0)}
    rows = []
    for exp, d, t in (("hydra-fig17-a", 0.2, 0.1), ("hydra-fig17-b", 2.0, 0.5), ("hydra-fig17-c", 1.0, 0.3)):
        for trial in ("t0", "t1", "t2"):
            rows += [(exp, trial, "double-bounce", "human", d), (exp, trial, "triple-bounce", "human", t),
                     (exp, trial, "single-bounce", "human", 9.0)]
    rows.append(("hydra-fig12-setup1-s0", "t0", "double-bounce", "human", 5.0))  # not Fig. 17
    out = {r["quantity"]: r["value"] for r in fig17_rows(rows, keys)}
    assert out["fig17 median error (orders <= 2, as the paper), 1 reflectors"] == pytest.approx(0.2)
    assert out["fig17 median error (orders <= 2, as the paper), 4 reflectors"] == pytest.approx(2.0)
    assert out["fig17 median error (orders <= 3), 4 reflectors"] == pytest.approx(0.5)
    assert out["fig17 median error (orders <= 2, as the paper) reflectors 1 / 4"] == pytest.approx(0.1)
    assert out["fig17 median error (orders <= 3) reflectors 1 / 4"] == pytest.approx(0.2)
    assert out["fig17 median error (orders <= 2, as the paper), sweep +-10 deg"] == pytest.approx(1.0)
    assert not any("sweep +-10 / " in q for q in out)  # one sweep width: no ratio
    assert len(out) == 2 * (2 + 1 + 1)
