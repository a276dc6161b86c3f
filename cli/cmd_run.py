"""``radarflow run hydra|mpl|muldar``: one algorithm over one experiment."""

from __future__ import annotations

import json
from enum import Enum
from typing import Annotated

import typer

from radarflow.cli.common import DebugOpt, JsonOpt, SchedulerOpt, StoreOpt, emit, handle_errors, info, store_root


class Algorithm(str, Enum):
    hydra = "hydra"
    mpl = "mpl"
    muldar = "muldar"


ParamOpt = Annotated[
    list[str] | None,
    typer.Option("--param", "-p", help="key=value, repeatable (e.g. method=exact, preset=reference, cap=6)."),
]


def register(app: typer.Typer) -> None:
    @app.command("run")
    @handle_errors
    def run(
        algorithm: Annotated[Algorithm, typer.Argument(help="hydra | mpl | muldar")],
        experiment: Annotated[str | None, typer.Option("--experiment", "-e", help="Experiment name in the store.")] = None,
        param: ParamOpt = None,
        list_params: Annotated[bool, typer.Option(
            "--list-params", help="Print the algorithm's parameters with their defaults and exit.")] = False,
        sweep_id: Annotated[str, typer.Option("--sweep-id", help="Results partition ([a-z][a-z0-9_-]*).")] = "adhoc",
        trial: Annotated[list[str] | None, typer.Option("--trial", help="Only these trials (repeatable).")] = None,
        scheduler: SchedulerOpt = None,
        store: StoreOpt = None,
        json_out: JsonOpt = False,
        debug: DebugOpt = False,
    ) -> None:
        """Run an algorithm on every capture of an experiment: maps to the store, detections + metrics to Parquet.

        `--list-params` prints every parameter with its default.
        `--param method=exact` runs the exact twins (hydra, muldar); `--param preset=reference` selects
        MULDAR's public-code preset.  Results land under <store>/results/ (query them with `radarflow results`).
        """
        from radarflow.flows.engine import run_algorithm
        from radarflow.flows.runs import param_table, parse_params
        from radarflow.schemas.results import SWEEP_ID_RE

        if list_params:
            rows = param_table(algorithm.value)
            human = "\n".join(f"{r['name']}={json.dumps(r['default'])}" + (f"  # {r['description']}" if r["description"] else "")
                              for r in rows)
            emit(rows, json_out, human)
            return
        if not experiment:
            raise ValueError("run: give --experiment NAME (radarflow catalog list shows them)")
        if not SWEEP_ID_RE.match(sweep_id):
            raise ValueError(f"--sweep-id {sweep_id!r} must match [a-z][a-z0-9_-]*")
        root = store_root(store)
        out = run_algorithm(root, algorithm.value, experiment, parse_params(param or []), sweep_id=sweep_id,
                            trials=trial or None, scheduler=scheduler,
                            on_start=lambda n: info(f"running {algorithm.value} on {experiment}: {n} unit(s) ..."))
        for o in out:
            for w in o.get("warnings", []):
                info(f"warning: {o['unit']['experiment']} {o['unit']['trial']}: {w}")
        n_det = sum(o.get("detections", 0) for o in out)
        human = f"{algorithm.value}: {len(out)} unit(s), {n_det} detection(s), results in {root}/results (sweep_id={sweep_id})"
        emit(out, json_out, human)

    @app.command("reproduce")
    @handle_errors
    def reproduce(
        algorithm: Annotated[Algorithm, typer.Argument(help="hydra | mpl | muldar")],
        quick: Annotated[bool, typer.Option("--quick", help="Fewer scenes and seeds (minutes instead of hours).")] = False,
        scheduler: SchedulerOpt = None,
        store: StoreOpt = None,
        json_out: JsonOpt = False,
        debug: DebugOpt = False,
    ) -> None:
        """Reproduce a paper's headline comparison on simulated scenes (a sweep, then bootstrap statistics)."""
        from radarflow.flows.reproduce import format_table
        from radarflow.flows.reproduce import reproduce as run_repro

        out = run_repro(algorithm.value, store_root(store), quick=quick, scheduler=scheduler)
        emit(out, json_out, format_table(out))
