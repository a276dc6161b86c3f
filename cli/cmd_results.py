"""``radarflow results query|summary|explain``: DuckDB over the Parquet results."""

from __future__ import annotations

from typing import Annotated

import typer

from radarflow.cli.common import (
    AllRunsOpt,
    CodeVersionOpt,
    DebugOpt,
    JsonOpt,
    StoreOpt,
    code_version_filter,
    emit,
    handle_errors,
    info,
    store_root,
)

# Statistics over every defined value, +inf included (a miss: no detection at all, so its error is
# infinite and the median and mean must not leave it out); `undefined` counts the NaN rows (e.g.
# precision of a run with no scored detection, 0 / 0), which are listed rather than silently dropped.
SUMMARY_SQL = """
SELECT experiment, algorithm, variant, metric, unit{extra_cols},
       count(*) FILTER (WHERE NOT isnan(value)) AS n,
       count(*) FILTER (WHERE value = 'inf'::DOUBLE) AS infinite,
       count(*) FILTER (WHERE value IS NULL OR isnan(value)) AS undefined,
       median(value) FILTER (WHERE NOT isnan(value)) AS median,
       quantile_cont(value, 0.9) FILTER (WHERE NOT isnan(value)) AS p90,
       avg(value) FILTER (WHERE NOT isnan(value)) AS mean
FROM metrics
WHERE true {where}
GROUP BY ALL ORDER BY experiment, algorithm, metric, variant{extra_cols}
"""


def _table(cols, rows) -> str:
    if not rows:
        return "(no rows)"
    cells = [[("" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))) for v in r] for r in rows]
    widths = [max(len(c), *(len(r[i]) for r in cells)) for i, c in enumerate(cols)]
    line = lambda vals: "  ".join(v.ljust(w) for v, w in zip(vals, widths))  # noqa: E731
    return "\n".join([line(cols), line(["-" * w for w in widths])] + [line(r) for r in cells])


def _with_differing_params(cols: list[str], rows: list[tuple]) -> tuple[list[str], list[tuple]]:
    """Replace the ``params_json`` column by ``params``: only the parameters whose values differ between
    the parameter sets of the same algorithm (``-`` where a set lacks one), ``(all equal)`` where none do."""
    import json

    i_alg, i_params = cols.index("algorithm"), cols.index("params_json")
    sets: dict[str, dict[str, dict]] = {}
    for r in rows:
        sets.setdefault(r[i_alg], {})[r[i_params]] = json.loads(r[i_params] or "{}")
    shown = {}
    for alg, by_json in sets.items():
        keys = sorted({k for p in by_json.values() for k in p})
        differ = [k for k in keys if len({json.dumps(p[k], sort_keys=True) if k in p else None for p in by_json.values()}) > 1]
        for text, p in by_json.items():
            shown[alg, text] = ", ".join(f"{k}={json.dumps(p[k]) if k in p else '-'}" for k in differ) or "(all equal)"
    out = [r[:i_params] + (shown[r[i_alg], r[i_params]],) + r[i_params + 1:] for r in rows]
    return [*cols[:i_params], "params", *cols[i_params + 1:]], out


def _cells_read(store, info: dict) -> list[str]:
    """The store cells a run read (its product's ``unit``: cells + background), else the trial's cells."""
    import json

    found = store.find_product(info["experiment"], info["algorithm"], info["run_key"])
    if found is not None:
        unit = json.loads(found[1].attrs.get("unit", "{}"))
        return list(unit.get("cells", [])) + list(unit.get("background", []))
    return sorted(k for k in store.ledger(info["experiment"]) if k.endswith("__" + info["trial"]))


def register(app: typer.Typer) -> None:
    results_app = typer.Typer(help="Query the Parquet results with DuckDB (views: detections, metrics).", no_args_is_help=True)
    app.add_typer(results_app, name="results")

    @results_app.command("query")
    @handle_errors
    def query(
        sql: Annotated[str, typer.Argument(help="DuckDB SQL over the views `detections` and `metrics`.")],
        store: StoreOpt = None,
        json_out: JsonOpt = False,
        debug: DebugOpt = False,
    ) -> None:
        """Run SQL on the results. DuckDB SQL can read and write files with your permissions: query, don't paste."""
        import duckdb

        from radarflow.catalog import results as rs
        from radarflow.catalog.storage import Location

        try:
            cols, rows = rs.query(Location.parse(store_root(store)), sql)
        except duckdb.Error as e:
            raise ValueError(f"SQL error: {str(e).splitlines()[0]}") from None
        emit([dict(zip(cols, r)) for r in rows], json_out, _table(cols, rows))

    @results_app.command("summary")
    @handle_errors
    def summary(
        experiment: Annotated[str | None, typer.Option("--experiment", "-e")] = None,
        algorithm: Annotated[str | None, typer.Option("--algorithm", "-a")] = None,
        sweep_id: Annotated[str | None, typer.Option("--sweep-id", help="Only this results partition.")] = None,
        code_version: CodeVersionOpt = None,
        all_runs: AllRunsOpt = False,
        by_params: Annotated[bool, typer.Option(
            "--by-params", help="One row per parameter set (params_json) instead of pooling them.")] = False,
        store: StoreOpt = None,
        json_out: JsonOpt = False,
        debug: DebugOpt = False,
    ) -> None:
        """Median / 90th percentile / mean of every metric per experiment, algorithm and variant.

        `n` counts the values the statistics use, `infinite` those that are +inf (an error with no
        detection at all: kept, so a miss raises the median instead of dropping out), `undefined` the
        NaN rows (precision is NaN where a run has no scored detection). Runs with different parameters
        are pooled unless `--by-params` splits them; the table then shows the parameters that differ
        between the sets (`--json` gives each set's full params_json).

        Runs of every code version are pooled unless `--code-version` picks one (a rerun after a code
        change adds rows under new run keys). With `--sweep-id`, only the runs of the sweep's latest
        complete run count, and without it each sweep's (a note says how many are left out); `--all-runs`
        pools them all.
        """
        from radarflow.catalog import results as rs
        from radarflow.catalog.storage import Location

        loc = Location.parse(store_root(store))
        con = rs.connect(loc)
        # a misspelt name is an error, not "(no rows)"; a code version without runs (yet) is an empty answer
        rs.require_known(con, "metrics", experiment=experiment, algorithm=algorithm, sweep_id=sweep_id)
        where, args = "", []
        for col, val in (("experiment", experiment), ("algorithm", algorithm), ("sweep_id", sweep_id),
                         ("code_version", code_version_filter(code_version))):
            if val:
                where += f" AND {col} = ?"
                args.append(val)
        current, current_args = rs.current_runs(con, loc, sweep_id, all_runs, where, args, note=info)
        where, args = where + current, args + current_args
        cur = con.execute(SUMMARY_SQL.format(where=where, extra_cols=", params_json" if by_params else ""), args)
        cols, rows = [d[0] for d in cur.description], cur.fetchall()
        records = [dict(zip(cols, r)) for r in rows]
        if by_params:
            cols, rows = _with_differing_params(cols, rows)
        emit(records, json_out, _table(cols, rows))

    @results_app.command("explain")
    @handle_errors
    def explain(
        run_key: Annotated[str, typer.Argument(help="A run_key from the detections/metrics tables.")],
        store: StoreOpt = None,
        json_out: JsonOpt = False,
        debug: DebugOpt = False,
    ) -> None:
        """Parameters, code and data versions, and the source files behind a result row."""
        from radarflow.catalog import results as rs
        from radarflow.catalog.storage import Location
        from radarflow.catalog.store import Store

        root = store_root(store)
        out = rs.explain(Location.parse(root), run_key)
        s = Store(root)
        led = s.ledger(out["experiment"]) if s.has(out["experiment"]) else {}
        cells = _cells_read(s, out) if led else []
        out["cells"] = cells
        out["data_changed"] = bool(cells) and all(c in led for c in cells) and (
            s.data_version(out["experiment"], cells) != out["data_version"])
        sources = sorted({src["path"] + "  sha256=" + src["sha256"][:16] for c in cells if c in led
                          for src in led[c]["sources"]})
        out["sources"] = sources
        human = "\n".join(f"{k}: {v}" for k, v in out.items() if k not in ("sources", "cells")) + "\nsources:\n  " + "\n  ".join(sources)
        emit(out, json_out, human)
