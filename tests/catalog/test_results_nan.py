"""NaN in the Parquet results: every query through the views of ``connect`` sees it (duckdb/duckdb#25521)."""

import math

from radarflow.catalog import results as rs
from radarflow.catalog.storage import Location

BASE = {"experiment": "e", "trial": "t0", "algorithm": "hydra", "variant": "single-bounce", "unit": "1",
        "sweep_id": "adhoc", "params_json": "{}", "code_version": "x", "data_version": "d", "metric": "precision_0p3"}


def _store_with_nan(tmp_path) -> Location:
    """7 NaN and 3 zero values in one file (pyarrow writes min = max = 0 for its row group), 0.5 in another."""
    loc = Location.parse(str(tmp_path / "store"))
    values = [math.nan] * 7 + [0.0] * 3
    rows = [dict(BASE, run_key="a" * 16, value=v, target_id=f"h{i}") for i, v in enumerate(values)]
    rs.write_part(loc, "metrics", rows, sweep_id="adhoc", algorithm="hydra", run_key="a" * 16)
    rs.write_part(loc, "metrics", [dict(BASE, run_key="b" * 16, value=0.5, target_id="h0")],
                  sweep_id="adhoc", algorithm="hydra", run_key="b" * 16)
    det = {"experiment": "e", "trial": "t0", "algorithm": "hydra", "variant": "single-bounce", "order": 1,
           "run_key": "a" * 16, "sweep_id": "adhoc", "data_version": "d", "code_version": "x"}
    rs.write_part(loc, "detections", [dict(det, x_m=1.0, y_m=2.0, score=math.nan), dict(det, x_m=1.5, y_m=2.0, score=3.0)],
                  sweep_id="adhoc", algorithm="hydra", run_key="a" * 16)
    return loc


def _one(loc, sql):
    return rs.query(loc, sql)[1][0][0]


def test_where_filters_see_nan_rows(tmp_path):
    loc = _store_with_nan(tmp_path)
    _, rows = rs.query(loc, "SELECT value FROM metrics WHERE isnan(value)")
    assert len(rows) == 7 and all(math.isnan(v) for (v,) in rows)
    assert _one(loc, "SELECT count(*) FILTER (WHERE isnan(value)) FROM metrics") == 7
    assert _one(loc, "SELECT count(*) FROM metrics WHERE NOT isnan(value)") == 4
    assert _one(loc, "SELECT count(*) FROM metrics WHERE value = 0") == 3  # the NaN rows are not 0
    assert _one(loc, "SELECT count(*) FROM metrics WHERE value != 0") == 8  # NaN is not 0
    assert _one(loc, "SELECT count(*) FROM detections WHERE isnan(score)") == 1


def test_summary_style_aggregates_count_nan_rows(tmp_path):
    loc = _store_with_nan(tmp_path)
    _, rows = rs.query(loc, "SELECT metric, count(*) FILTER (WHERE NOT isnan(value)) AS n, "
                            "count(*) FILTER (WHERE value IS NULL OR isnan(value)) AS undefined, "
                            "median(value) FILTER (WHERE NOT isnan(value)) AS median "
                            "FROM metrics WHERE experiment = 'e' GROUP BY ALL")
    assert rows == [("precision_0p3", 4, 7, 0.0)]
