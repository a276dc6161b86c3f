"""``radarflow results query|summary|explain``: DuckDB over the Parquet results."""

from __future__ import annotations

from typing import Annotated

import typer

from radarflow.cli.common import DebugOpt, JsonOpt, StoreOpt, emit, handle_errors, store_root

# Statistics over the finite values; `undefined` counts the NaN rows (e.g. precision of a run
# with no scored detection, 0 / 0), which are listed rather than silently dropped.
SUMMARY_SQL = """
SELECT experiment, algorithm, variant, metric, unit,
       count(*) FILTER (WHERE isfinite(value)) AS n,
       count(*) FILTER (WHERE value IS NULL OR NOT isfinite(value)) AS undefined,
       median(value) FILTER (WHERE isfinite(value)) AS median,
       quantile_cont(value, 0.9) FILTER (WHERE isfinite(value)) AS p90,
       avg(value) FILTER (WHERE isfinite(value)) AS mean
FROM metrics
WHERE true {where}
GROUP BY ALL ORDER BY experiment, algorithm, metric, variant
"""


def _table(cols, rows) -> str:
    if not rows:
        return "(no rows)"
    cells = [[("" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))) for v in r] for r in rows]
    widths = [max(len(c), *(len(r[i]) for r in cells)) for i, c in enumerate(cols)]
    line = lambda vals: "  ".join(v.ljust(w) for v, w in zip(vals, widths))  # noqa: E731
    return "\n".join([line(cols), line(["-" * w for w in widths])] + [line(r) for r in cells])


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
        code_version: Annotated[str | None, typer.Option(
            "--code-version", help="Only the runs of this code version (`current`: this checkout's).")] = None,
        store: StoreOpt = None,
        json_out: JsonOpt = False,
        debug: DebugOpt = False,
    ) -> None:
        """Median / 90th percentile / mean of every metric per experiment, algorithm and variant.

        `n` counts the finite values the statistics use; `undefined` the NaN rows (precision is
        NaN where a run has no scored detection).

        Runs of every code version are pooled unless `--code-version` picks one (a rerun after a code
        change adds rows under new run keys).
        """
        from radarflow.catalog import results as rs
        from radarflow.catalog.storage import Location
        from radarflow.catalog.version import code_version as current

        where, args = "", []
        for col, val in (("experiment", experiment), ("algorithm", algorithm), ("sweep_id", sweep_id),
                         ("code_version", current() if code_version == "current" else code_version)):
            if val:
                where += f" AND {col} = ?"
                args.append(val)
        con = rs.connect(Location.parse(store_root(store)))
        cur = con.execute(SUMMARY_SQL.format(where=where), args)
        cols, rows = [d[0] for d in cur.description], cur.fetchall()
        emit([dict(zip(cols, r)) for r in rows], json_out, _table(cols, rows))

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
        sources = sorted({src["path"] + "  sha256=" + src["sha256"][:16] for e in led.values() for src in e["sources"]})
        out["sources"] = sources
        human = "\n".join(f"{k}: {v}" for k, v in out.items() if k != "sources") + "\nsources:\n  " + "\n  ".join(sources)
        emit(out, json_out, human)
