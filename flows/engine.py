"""Prefect flows around :mod:`radarflow.flows.runs`: one flow run per job, one task per unit.

Tasks run on a ``ThreadPoolTaskRunner`` by default (no cluster start-up for a
single job), or on an existing dask.distributed cluster through prefect-dask
when ``scheduler`` is given (``--scheduler ADDRESS``).  Sweeps
(:mod:`radarflow.flows.sweeps`) start one LocalCluster per process.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict

from prefect import flow, task
from prefect.task_runners import ThreadPoolTaskRunner

from radarflow.catalog.store import Store
from radarflow.flows.reaper import watch_children
from radarflow.flows.runs import Unit, plan_units, resolve_params, run_unit


@task(name="run-unit", retries=1, retry_delay_seconds=2, task_run_name="{alg}:{unit[trial]}:{unit[radar]}")
def unit_task(store_url: str, alg: str, unit: dict, params: dict, sweep_id: str, resume: bool) -> dict:
    return run_unit(store_url, alg, Unit.from_dict(unit), params, sweep_id, resume=resume)


@flow(name="radarflow-run")
def run_flow(store_url: str, alg: str, units: list[dict], params: dict, sweep_id: str = "adhoc", resume: bool = False) -> list[dict]:
    futures = [unit_task.submit(store_url, alg, u, params, sweep_id, resume) for u in units]
    return [f.result() for f in futures]


def check_scheduler(address: str, timeout_s: float = 10.0) -> None:
    """Fail with one line (before any flow starts) when no dask scheduler answers at ``address``."""
    import logging

    from distributed import Client

    quiet = logging.getLogger("distributed")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)
    try:
        with Client(address, timeout=timeout_s):
            pass
    except (OSError, TimeoutError) as e:
        raise ValueError(f"--scheduler {address}: no dask scheduler answers there within {timeout_s:g} s "
                         f"({type(e).__name__}); start one (`dask scheduler`) or leave --scheduler out") from None
    finally:
        quiet.setLevel(level)


def task_runner(scheduler: str | None):
    if scheduler:
        from prefect_dask import DaskTaskRunner

        return DaskTaskRunner(address=scheduler)
    return ThreadPoolTaskRunner(max_workers=2)


def run_algorithm(
    store_url: str,
    alg: str,
    experiment: str,
    params: dict,
    *,
    sweep_id: str = "adhoc",
    trials: list[str] | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    on_start: Callable[[int], None] | None = None,
) -> list[dict]:
    """Validate everything up front (bad input fails before Prefect starts), then run the flow.

    ``on_start(n_units)`` is called after the validation, before the flow starts (the CLI's progress line,
    so that a bad input prints its one error line only).
    """
    resolve_params(alg, params)
    units = plan_units(Store(store_url), alg, experiment, trials)
    if scheduler:
        check_scheduler(scheduler)
    watch_children()  # a `kill -9` of this process must not leave the ephemeral Prefect server running
    if on_start is not None:
        on_start(len(units))
    f = run_flow.with_options(task_runner=task_runner(scheduler), flow_run_name=f"{alg}-{experiment}")
    return f(store_url, alg, [asdict(u) for u in units], params, sweep_id, resume)


@task(name="sweep-unit", retries=2, retry_delay_seconds=1, task_run_name="{alg}:{job[unit][experiment]}:{job[unit][trial]}")
def sweep_task(store_url: str, alg: str, job: dict, sweep_id: str, resume: bool) -> dict:
    from radarflow.flows.sweeps import sweep_task_fn

    return sweep_task_fn(store_url, alg, job, sweep_id, resume)


@flow(name="radarflow-sweep")
def sweep_flow(spec_path: str, store_url: str, resume: bool = True, progress: bool = True) -> dict:
    """One flow run per sweep; its tasks run on the task runner given by ``run_sweep``."""
    from radarflow.flows.sweeps import sweep_body

    return sweep_body(spec_path, store_url, resume, progress, sweep_task.submit)


@flow(name="radarflow-scheduled-sweep")
def scheduled_sweep(spec_path: str, store_url: str, scheduler: str | None = None) -> dict:
    """What ``radarflow sweep schedule`` serves: each scheduled run runs the sweep (resuming) as a subflow."""
    from radarflow.flows.sweeps import run_sweep

    return run_sweep(spec_path, store_url, scheduler=scheduler, resume=True, progress=False, processes=False)


def serve_sweep(spec_path: str, store_url: str, *, cron: str | None = None, interval: float | None = None,
                scheduler: str | None = None) -> None:
    """Serve the sweep on a schedule against a running Prefect server (``radarflow server start``)."""
    from pathlib import Path

    from radarflow.flows.sweeps import load_spec

    spec = load_spec(spec_path)
    watch_children()
    scheduled_sweep.serve(
        name=spec.sweep_id,
        cron=cron,
        interval=interval,
        parameters={"spec_path": str(Path(spec_path).resolve()), "store_url": store_url, "scheduler": scheduler},
        pause_on_shutdown=True,  # stopped serving = no schedule: the server must not queue Late runs for later
        limit=1,  # one sweep run at a time; a late run resumes what the previous one left
    )
