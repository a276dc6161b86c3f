"""SPEC section 4: results tables as hive-partitioned Parquet, queried with DuckDB.

``<store>/results/<table>/sweep_id=<id>/algorithm=<name>/part-<run_key>.parquet``;
the partition columns are also stored in each file.  A file is written to a
unique temporary name and renamed, so re-running the same work replaces it
(never duplicates rows) and concurrent writers of different runs never
clobber each other.
"""

from __future__ import annotations

import difflib
import io
import json
import re
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from radarflow.catalog.storage import Location
from radarflow.schemas.results import ALGORITHMS, SWEEP_ID_RE, TABLES

RUN_KEY_RE = re.compile(r"^[0-9a-f]{16}$")


def part_path(table: str, sweep_id: str, algorithm: str, run_key: str) -> tuple[str, ...]:
    if table not in TABLES:
        raise ValueError(f"unknown results table {table!r}; valid: {', '.join(TABLES)}")
    if not SWEEP_ID_RE.match(sweep_id):
        raise ValueError(f"sweep_id {sweep_id!r} must match [a-z][a-z0-9_-]*")
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm {algorithm!r}; valid: {', '.join(ALGORITHMS)}")
    if not RUN_KEY_RE.match(run_key):
        raise ValueError(f"run_key {run_key!r} is not 16 hex digits")
    return ("results", table, f"sweep_id={sweep_id}", f"algorithm={algorithm}", f"part-{run_key}.parquet")


def to_table(table: str, rows: Iterable[dict[str, Any]]) -> pa.Table:
    """Rows -> a pyarrow Table with exactly the SPEC schema (missing optional values become null)."""
    schema = TABLES[table]
    rows = list(rows)
    now = datetime.now(timezone.utc)
    cols = {}
    for f in schema:
        vals = [r.get(f.name, now if f.name == "created_utc" else None) for r in rows]
        cols[f.name] = pa.array(vals, type=f.type)
    return pa.table(cols, schema=schema)


def write_part(loc: Location, table: str, rows: list[dict], *, sweep_id: str, algorithm: str, run_key: str) -> str:
    """Write one run's rows atomically; returns the file's path under the store."""
    for r in rows:
        if r.get("run_key") != run_key or r.get("sweep_id") != sweep_id or r.get("algorithm") != algorithm:
            raise ValueError(f"row {r!r} does not belong to run {run_key} / sweep {sweep_id} / {algorithm}")
    if table == "metrics":
        ident = [(r["metric"], r.get("target_id")) for r in rows]
        dup = next((i for i in ident if ident.count(i) > 1), None)
        if dup:
            raise ValueError(f"run {run_key}: metric {dup[0]!r} for target {dup[1]!r} appears twice")
    buf = io.BytesIO()
    pq.write_table(to_table(table, rows), buf, compression="zstd")
    parts = part_path(table, sweep_id, algorithm, run_key)
    loc.write_bytes(buf.getvalue(), *parts)
    return "/".join(parts)


def has_part(loc: Location, table: str, *, sweep_id: str, algorithm: str, run_key: str) -> bool:
    return loc.exists(*part_path(table, sweep_id, algorithm, run_key))


def connect(loc: Location):
    """A DuckDB connection with views ``detections`` and ``metrics`` over the store's Parquet files.

    The connection is in-memory; the views read Parquet files only.  Note that
    DuckDB SQL can itself read and write arbitrary local files (``COPY``,
    ``read_csv``...): ``results query`` runs with the user's own permissions.
    """
    import duckdb

    con = duckdb.connect(":memory:")
    if not loc.is_local:
        con.register_filesystem(loc.fs)
    for table, schema in TABLES.items():
        files = _parquet_files(loc, table)
        if files:
            lst = ", ".join("'" + f.replace("'", "''") + "'" for f in files)
            # can_have_nan: pyarrow's row-group min/max statistics leave NaN out, and without this DuckDB
            # trusts them to prune filters such as isnan(value) (duckdb/duckdb#25521)
            con.execute(f"CREATE VIEW {table} AS SELECT * FROM read_parquet([{lst}], hive_partitioning=false, "
                        "union_by_name=true, can_have_nan=true)")
        else:
            empty = schema.empty_table()  # noqa: F841 - referenced by name in the SQL below
            con.execute(f"CREATE TABLE {table} AS SELECT * FROM empty")
    return con


def distinct(con, table: str, column: str) -> list[str]:
    """The sorted distinct non-null values of ``column`` in ``table`` (a view of :func:`connect`)."""
    if table not in TABLES or column not in TABLES[table].names:
        raise ValueError(f"no column {column!r} in results table {table!r}")
    sql = f'SELECT DISTINCT "{column}" FROM {table} WHERE "{column}" IS NOT NULL ORDER BY 1'
    return [r[0] for r in con.execute(sql).fetchall()]


def unknown_value(what: str, value: str, choices: Iterable[str], *, label: str = "known", none: str = "none") -> str:
    """``"<what> 'x' (closest: 'y'); known: a, b, c"``: the message for a name that nothing matches."""
    choices = list(choices)
    close = difflib.get_close_matches(value, choices, n=1)
    hint = f" (closest: {close[0]!r})" if close else ""
    shown = ", ".join(choices[:12]) + (f" and {len(choices) - 12} more" if len(choices) > 12 else "")
    return f"{what} {value!r}{hint}; {label}: {shown or none}"


def require_known(con, table: str, **filters: str | None) -> None:
    """Raise ``ValueError`` for the first filter value (``column=value``) that no row of ``table`` has.

    The message names the closest value the table has and lists them all, so that a misspelt sweep id
    or experiment reads as that and not as "no results".
    """
    for column, value in filters.items():
        if not value:  # not given (the callers' queries skip an empty filter too)
            continue
        known = distinct(con, table, column)
        if value not in known:
            raise ValueError(unknown_value(f"no {table} row has {column}", value, known, none="none (no results yet)"))


def _parquet_files(loc: Location, table: str) -> list[str]:
    base = loc.path("results", table)
    if not loc.fs.exists(base):
        return []
    found = sorted(p for p in loc.fs.find(base) if p.endswith(".parquet") and "/part-" in p and ".tmp-" not in p)
    if loc.is_local:
        return found
    proto = loc.fs.protocol if isinstance(loc.fs.protocol, str) else loc.fs.protocol[0]
    return [f"{proto}://{p.lstrip('/')}" for p in found]


def query(loc: Location, sql: str) -> tuple[list[str], list[tuple]]:
    con = connect(loc)
    try:
        cur = con.execute(sql)
        cols = [d[0] for d in cur.description] if cur.description else []
        return cols, cur.fetchall()
    finally:
        con.close()


def explain(loc: Location, run_key: str) -> dict:
    """Parameters, code and data versions and the source files behind a run key."""
    if not RUN_KEY_RE.match(run_key):
        raise ValueError(f"run_key {run_key!r} is not 16 hex digits")
    cols, rows = query(
        loc,
        f"SELECT experiment, trial, algorithm, variant, sweep_id, params_json, code_version, data_version, "
        f"min(created_utc) FROM metrics WHERE run_key = '{run_key}' GROUP BY ALL",
    )
    if not rows:
        raise ValueError(f"no metrics row has run_key {run_key!r}; list keys with: radarflow results query \"SELECT DISTINCT run_key FROM metrics\"")
    exp, trial, alg, variant, sweep, params, code, data, created = rows[0]
    return {
        "run_key": run_key,
        "experiment": exp,
        "trial": trial,
        "algorithm": alg,
        "variant": variant,
        "sweep_id": sweep,
        "params": json.loads(params),
        "code_version": code,
        "data_version": data,
        "created_utc": str(created),
    }


def sweep_run_keys(loc: Location, sweep_id: str) -> list[str] | None:
    """The run keys of the sweep's latest complete run (``results/sweeps/<id>.json``); ``None`` when there is
    no such record (ad-hoc runs, a sweep still running or interrupted, a record from before 2026-12-21).

    A sweep's partition keeps every run it ever wrote; after an edited spec or scene file or a code change,
    the runs of earlier specs and code versions would otherwise be pooled with its current ones.
    """
    parts = ("results", "sweeps", f"{sweep_id}.json")
    if not SWEEP_ID_RE.match(sweep_id) or not loc.exists(*parts):
        return None
    rec = loc.read_json(*parts)
    keys = rec.get("run_keys")
    return list(keys) if rec.get("status") == "complete" and isinstance(keys, list) else None


@dataclass(frozen=True)
class LeftOut:
    """The runs :func:`current_runs_clause` leaves out, by what changed since they were made.

    ``code``: an earlier code version made them, and the sweep's latest run makes the same settings
    (experiment, trial, variant, parameters, data version) again under new run keys; ``spec``: the same
    code version, but settings the sweep no longer makes (an edited spec or scene file, re-ingested data);
    ``both``: an earlier code version and settings it no longer makes.
    """

    code: int = 0
    spec: int = 0
    both: int = 0

    @property
    def count(self) -> int:
        return self.code + self.spec + self.both


# one row per left-out run: whether a current run has its code version, and whether one has its settings
_LEFT_OUT_SQL = """
WITH cur AS (SELECT DISTINCT experiment, trial, variant, params_json, data_version, code_version
             FROM metrics WHERE list_contains(?, run_key)),
old AS (SELECT DISTINCT run_key, experiment, trial, variant, params_json, data_version, code_version
        FROM metrics WHERE true {where} AND NOT list_contains(?, run_key)),
judged AS (
  SELECT run_key,
         NOT EXISTS (SELECT 1 FROM cur WHERE cur.code_version IS NOT DISTINCT FROM old.code_version) AS new_code,
         EXISTS (SELECT 1 FROM cur WHERE cur.experiment IS NOT DISTINCT FROM old.experiment
                 AND cur.trial IS NOT DISTINCT FROM old.trial AND cur.variant IS NOT DISTINCT FROM old.variant
                 AND cur.params_json IS NOT DISTINCT FROM old.params_json
                 AND cur.data_version IS NOT DISTINCT FROM old.data_version) AS still_made
  FROM old)
SELECT count(DISTINCT run_key) FILTER (WHERE new_code AND still_made),
       count(DISTINCT run_key) FILTER (WHERE NOT new_code),
       count(DISTINCT run_key) FILTER (WHERE new_code AND NOT still_made)
FROM judged
"""


def current_runs_clause(con, loc: Location, sweep_id: str | None, all_runs: bool, where: str,
                        args: list) -> tuple[str, list, LeftOut]:
    """For a query over ``metrics WHERE true {where}`` of one sweep: the SQL that keeps only the runs of its
    latest complete run (``" AND list_contains(?, run_key)"``), its argument, and the runs it leaves out.
    Nothing is added with ``all_runs``, without ``sweep_id``, or when :func:`sweep_run_keys` is ``None``."""
    keys = None if all_runs or not sweep_id else sweep_run_keys(loc, sweep_id)
    if keys is None:
        return "", [], LeftOut()
    code, spec, both = con.execute(_LEFT_OUT_SQL.format(where=where), [keys, *args, keys]).fetchone()
    return " AND list_contains(?, run_key)", [keys], LeftOut(code=int(code), spec=int(spec), both=int(both))


def current_runs(con, loc: Location, sweep_id: str | None, all_runs: bool, where: str, args: list,
                 note=None) -> tuple[str, list]:
    """The SQL (appended to ``WHERE true {where}``) and its arguments that keep each sweep's current runs.

    ``sweep_id`` given: that sweep's latest complete run (:func:`current_runs_clause`).  ``None``: every
    sweep the rows hold, each with its own latest complete run's runs, and every run of a sweep without a
    record (ad-hoc runs), so ``results summary``, ``plot cdf`` and the notebook count the same rows with or
    without ``--sweep-id``.  ``note`` is called with each :func:`left_out_note`; ``all_runs`` keeps every run.
    """
    if all_runs:
        return "", []
    sweeps = [(sweep_id,)] if sweep_id else con.execute(
        "SELECT DISTINCT sweep_id FROM metrics WHERE true" + where + " ORDER BY 1", args).fetchall()
    parts, part_args, narrowed = [], [], False
    for (sweep,) in sweeps:
        current, current_args, left = current_runs_clause(con, loc, sweep, False, where + " AND sweep_id = ?", [*args, sweep])
        if note is not None and (text := left_out_note(sweep, left)) is not None:
            note(text)
        parts.append("(sweep_id = ?" + current + ")")
        part_args += [sweep, *current_args]
        narrowed = narrowed or bool(current)
    if not narrowed:  # no sweep here has a record of its latest run: every row counts
        return "", []
    return " AND (" + " OR ".join(parts) + ")", part_args


_WHY = {"code": "the code version changed", "spec": "the spec, a scene file or the data changed",
        "both": "the code version and the spec, a scene file or the data changed"}


def left_out_note(sweep_id: str | None, left: LeftOut) -> str | None:
    """The note ``results summary``, ``plot cdf`` and ``notebooks/results.ipynb`` print when
    :func:`current_runs_clause` leaves runs out, saying why they are not the sweep's current runs."""
    if not left.count:
        return None
    why = [(n, _WHY[cause]) for cause, n in (("code", left.code), ("spec", left.spec), ("both", left.both)) if n]
    because = f" because {why[0][1]}" if len(why) == 1 else ": " + ", ".join(f"{n} because {t}" for n, t in why)
    return f"note: {left.count} earlier runs of sweep {sweep_id!r} are left out{because}; --all-runs includes them"
