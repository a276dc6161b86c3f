"""Sweeps: experiments x parameter grid x seeds, one Prefect flow run, tasks on dask.distributed.

A sweep spec (YAML, validated by :class:`SweepSpec`)::

    sweep_id: hydra-grid                 # [a-z][a-z0-9_-]*; results partition
    algorithm: hydra                     # hydra | mpl | muldar
    experiments:
      - name: hydra-fig9                 # already in the catalog (radarflow ingest ...)
      - scenario: hydra-fig12-setup1     # simulated into the store on demand,
        seeds: [0, 1, 2]                 #   cached by (scenario, seed, set)
        set: {chirps: "2"}               #   radarflow simulate --list: each scenario's options
        params: {cap: 4}                 # optional: parameters for this entry only
                                         #   (override the sweep's params and grid)
    params: {method: fast}               # fixed parameters
    grid:
      product: {cap: [4, 6]}             # every combination
      zip: {}                            # lists walked together
    repeats: 1

A ready-to-run example is ``docs/sweeps/hydra-cap.yaml``.

Execution: every (experiment, unit, parameter set) is one Prefect task
running on a dask.distributed cluster through prefect-dask: an existing one
(``scheduler``) or one LocalCluster for the whole process.  Run keys are
deterministic; with ``resume`` (the default) a task whose metrics file exists
is skipped, so a killed sweep re-run finishes the job without duplicating
rows.  The spec, code version and data versions are stored at
``<store>/results/sweeps/<sweep_id>.json``.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import logging
import os
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from radarflow.catalog.store import Store
from radarflow.catalog.version import CODE_VERSION_ENV, code_version
from radarflow.flows.runs import plan_units, resolve_params, run_unit
from radarflow.schemas.results import SWEEP_ID_RE


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ExperimentRef(_Strict):
    name: str | None = None
    scenario: str | None = None
    seeds: list[int] = Field(default_factory=lambda: [0])
    set: dict[str, str] = Field(default_factory=dict)
    trials: list[str] | None = None
    params: dict[str, Any] = Field(default_factory=dict)

    @field_validator("set", mode="before")
    @classmethod
    def _set_as_text(cls, v):
        """``set`` holds ``radarflow simulate --set`` text; YAML numbers, booleans and lists are that text
        (``snr_db: 25`` is ``--set snr_db=25``, ``angles: [0, 30]`` is ``--set angles=0,30``)."""
        if not isinstance(v, dict):
            return v

        def text(x):
            if isinstance(x, bool):
                return str(x).lower()
            if isinstance(x, int | float):
                return repr(x)
            if isinstance(x, list) and all(isinstance(i, int | float | str) and not isinstance(i, bool) for i in x):
                return ",".join(i if isinstance(i, str) else repr(i) for i in x)
            return x

        return {k: text(x) for k, x in v.items()}

    @model_validator(mode="after")
    def _one_source(self):
        if (self.name is None) == (self.scenario is None):
            raise ValueError("give exactly one of 'name' (catalog experiment) or 'scenario' (simulated)")
        return self


class Grid(_Strict):
    product: dict[str, list[Any]] = Field(default_factory=dict)
    zip: dict[str, list[Any]] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _zip_lengths(self):
        lens = {len(v) for v in self.zip.values()}
        if len(lens) > 1:
            raise ValueError(f"grid.zip lists must have equal lengths, got {sorted(lens)}")
        both = set(self.product) & set(self.zip)
        if both:
            raise ValueError(f"parameter {sorted(both)[0]!r} is in both grid.product and grid.zip")
        return self

    def points(self) -> list[dict[str, Any]]:
        prod_keys = sorted(self.product)
        prods = [dict(zip(prod_keys, combo)) for combo in itertools.product(*(self.product[k] for k in prod_keys))]
        zkeys = sorted(self.zip)
        zips = [dict(zip(zkeys, vals)) for vals in zip(*(self.zip[k] for k in zkeys))] if zkeys else [{}]
        return [{**a, **b} for a in prods for b in zips]


class SweepSpec(_Strict):
    sweep_id: str = Field(pattern=SWEEP_ID_RE.pattern)
    algorithm: Literal["hydra", "mpl", "muldar"]
    experiments: list[ExperimentRef] = Field(min_length=1)
    params: dict[str, Any] = Field(default_factory=dict)
    grid: Grid = Field(default_factory=Grid)
    repeats: int = Field(default=1, ge=1, le=1000)
    description: str = ""

    def param_sets(self) -> list[dict[str, Any]]:
        return [{**self.params, **pt} for pt in self.grid.points()]


def load_spec(path: str | Path) -> SweepSpec:
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text())
    except OSError as e:
        raise ValueError(f"{p}: cannot read sweep spec: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise ValueError(f"{p}: not valid YAML: {getattr(e, 'problem', e)}") from None
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as e:
        msgs = []
        for err in e.errors():
            loc = "".join(f"[{x}]" if isinstance(x, int) else f".{x}" for x in err["loc"]).lstrip(".") or "spec"
            msgs.append(f"{loc}: {err['msg']}")
        raise ValueError(f"{p}: " + "; ".join(msgs)) from None
    spec = _files_beside_spec(spec, p)
    for ps in spec.param_sets():
        for i, ref in enumerate(spec.experiments):
            try:
                resolve_params(spec.algorithm, {**ps, **ref.params})
            except ValueError as e:  # name the spec's fields, not the CLI's --param
                where = f"experiments[{i}].params / params / grid" if ref.params else "params / grid"
                raise ValueError(f"{p}: {where}: {str(e).removeprefix('--param').lstrip(': ')}") from None
    return spec


def _files_beside_spec(spec: SweepSpec, path: Path) -> SweepSpec:
    """A relative file in ``set`` (a scene file) is read beside the spec file when it is there, else from the
    working directory (as ``radarflow simulate --set`` reads it): ``sweep run lab/sweep.yaml`` then finds
    ``scene: room.yaml`` next to the spec from any folder.  Such a path is made absolute."""
    from radarflow.ops.scenarios import load_all

    scenarios = load_all()
    refs = []
    for ref in spec.experiments:
        files = scenarios[ref.scenario].file_options if ref.scenario in scenarios else ()
        new = dict(ref.set)
        for k in files:
            v = new.get(k)
            if v and not Path(v).is_absolute() and (path.parent / v).is_file():
                new[k] = str((path.parent / v).resolve())
        refs.append(ref.model_copy(update={"set": new}) if new != ref.set else ref)
    return spec.model_copy(update={"experiments": refs})


def preflight(store: Store, spec: SweepSpec, path: str | Path) -> None:
    """Check what ``plan`` needs before any cluster or flow starts: catalog names exist, scenarios and
    their ``set`` options are known and their scene files parse (so a bad spec is one line, not a
    traceback from inside the flow)."""
    from radarflow.flows.simulate import check_scenario

    for i, ref in enumerate(spec.experiments):
        try:
            if ref.name is not None:
                store.require(ref.name)
            else:
                check_scenario(ref.scenario, dict(ref.set))
        except (ValueError, OSError) as e:
            raise ValueError(f"{path}: experiments[{i}]: {e}") from None


def scenario_experiment_name(ref: ExperimentRef, seed: int) -> str:
    from radarflow.flows.simulate import file_digests

    key: list = [ref.scenario, seed, sorted(ref.set.items())]
    files = file_digests(ref.scenario, dict(ref.set))
    if files:  # a scene file's content, not only its path (an edited file is simulated again)
        key.append(sorted(files.items()))
    digest = hashlib.sha256(json.dumps(key).encode()).hexdigest()[:8]
    return f"{ref.scenario}-s{seed}-{digest}"[:64]


def materialize(store: Store, ref: ExperimentRef) -> list[str]:
    """Catalog names for a reference; scenarios are simulated and ingested once (cached by parameters)."""
    if ref.name is not None:
        store.require(ref.name)
        return [ref.name]
    from radarflow.flows.simulate import simulate

    names = []
    for seed in ref.seeds:
        name = scenario_experiment_name(ref, seed)
        if not store.has(name) or store.missing_cells(name):  # new, or an ingest killed midway: finish it
            raw = Path(store.loc.path("raw", name)) if store.loc.is_local else Path(".cache/raw") / name
            manifest = raw / "experiment.yaml"
            if not _renamed_manifest(manifest, name):  # absent, or a simulation killed before its manifest
                manifest = simulate(ref.scenario, raw, seed=seed, overrides=dict(ref.set))
                data = yaml.safe_load(Path(manifest).read_text())
                data["experiment"] = name
                made = f"sweep-simulated: scenario {ref.scenario}, seed {seed}, set {json.dumps(dict(ref.set), sort_keys=True)}"
                data["description"] = f"{data.get('description') or ''} ({made})".strip()
                Path(manifest).write_text(yaml.safe_dump(data, sort_keys=False))
            store.ingest(manifest)  # resumes: completed cells are not redone
        names.append(name)
    return names


def _renamed_manifest(path: Path, name: str) -> bool:
    """Whether ``path`` is a finished simulation's manifest already renamed to ``name``."""
    try:
        return yaml.safe_load(path.read_text()).get("experiment") == name
    except (OSError, yaml.YAMLError, AttributeError):
        return False


def plan(store: Store, spec: SweepSpec) -> list[dict]:
    """Every task of the sweep: (experiment unit, parameter set, repeat).

    A scenario the simulator refuses (a ``set`` value out of range) fails naming its ``experiments[i]``
    entry, as the spec checks do.
    """
    jobs = []
    for i, ref in enumerate(spec.experiments):
        try:
            names = materialize(store, ref)
        except ValueError as e:
            raise ValueError(f"experiments[{i}] ({ref.scenario or ref.name}): {str(e).replace('--set ', 'set.')}") from None
        for name in names:
            for unit in plan_units(store, spec.algorithm, name, ref.trials):
                for ps in spec.param_sets():
                    for rep in range(spec.repeats):
                        params = {**ps, **ref.params, **({"repeat": rep} if spec.repeats > 1 else {})}
                        jobs.append({"unit": asdict(unit), "params": params})
    return jobs


def experiment_sources(spec: SweepSpec) -> dict[str, dict[str, Any]]:
    """Each experiment name the sweep reads -> the spec entry it came from: the catalog name, or the
    scenario, seed, ``set`` options and scene-file sha256 a simulated one was made from (its name is only
    a digest of these)."""
    from radarflow.flows.simulate import file_digests

    out: dict[str, dict[str, Any]] = {}
    for i, ref in enumerate(spec.experiments):
        if ref.name is not None:
            out[ref.name] = {"entry": i, "catalog": ref.name}
            continue
        files = file_digests(ref.scenario, dict(ref.set))
        for seed in ref.seeds:
            out[scenario_experiment_name(ref, seed)] = {
                "entry": i, "scenario": ref.scenario, "seed": seed, "set": dict(ref.set),
                **({"files_sha256": files} if files else {}),
            }
    return out


def stale_run_keys(store: Store, spec: SweepSpec, current: set[str]) -> list[str]:
    """Run keys in the sweep's metrics partition that the current spec no longer produces.

    They stay (results are never deleted), but they come from an earlier spec, scene file or code
    version; ``results summary`` and ``plot cdf`` of the sweep then pool them with the current rows
    unless filtered (``--code-version current``, or SQL on ``run_key``).
    """
    folder = ("results", "metrics", f"sweep_id={spec.sweep_id}", f"algorithm={spec.algorithm}")
    have = {f.removeprefix("part-").removesuffix(".parquet") for f in store.loc.listdir(*folder) if f.startswith("part-")}
    return sorted(have - current)


def _record(store: Store, spec: SweepSpec, jobs: list[dict], status: str, summary: dict | None = None,
            run_keys: list[str] | None = None) -> None:
    exps = sorted({j["unit"]["experiment"] for j in jobs})
    sources = experiment_sources(spec)
    parts = ("results", "sweeps", f"{spec.sweep_id}.json")
    old = store.loc.read_json(*parts) if store.loc.exists(*parts) else {}
    # experiments an earlier spec read keep their provenance: their runs stay in the partition (--all-runs)
    earlier = {**old.get("earlier_experiments", {}), **old.get("experiments", {})}
    earlier = {e: v for e, v in earlier.items() if e not in exps}
    store.loc.write_json(
        {
            "spec": spec.model_dump(mode="json"),
            "code_version": code_version(),
            "data_versions": {e: store.data_version(e) for e in exps},
            "experiments": {e: sources.get(e, {}) for e in exps},
            **({"earlier_experiments": earlier} if earlier else {}),
            **({"run_keys": run_keys} if run_keys is not None else {}),
            "tasks": len(jobs),
            "status": status,
            "summary": summary or {},
        },
        *parts,
    )


def mark_interrupted(spec_path: str | Path, store_url: str) -> None:
    """Set ``results/sweeps/<sweep_id>.json`` to status ``interrupted`` (a stopped ``sweep run``)."""
    spec = load_spec(spec_path)
    loc = Store(store_url).loc
    parts = ("results", "sweeps", f"{spec.sweep_id}.json")
    if loc.exists(*parts):
        rec = loc.read_json(*parts)
        if rec.get("status") != "running":  # a stop after the last task was recorded leaves "complete"
            return
        rec["status"] = "interrupted"
        loc.write_json(rec, *parts)


def sweep_task_fn(store_url: str, alg: str, job: dict, sweep_id: str, resume: bool) -> dict:
    from radarflow.flows.runs import Unit

    unit = Unit.from_dict(job["unit"])
    params = {k: v for k, v in job["params"].items() if k != "repeat"}
    return run_unit(store_url, alg, unit, params, sweep_id, resume=resume)


def sweep_body(spec_path: str, store_url: str, resume: bool, progress: bool, submit) -> dict:
    """The sweep flow's body; ``submit(store_url, alg, job, sweep_id, resume)`` returns a Prefect future."""
    from prefect.futures import as_completed
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    spec = load_spec(spec_path)
    store = Store(store_url)
    jobs = plan(store, spec)
    _record(store, spec, jobs, "running")
    futures = [submit(store_url, spec.algorithm, j, spec.sweep_id, resume) for j in jobs]
    done = skipped = 0
    keys: set[str] = set()
    from rich.console import Console

    with Progress(TextColumn(f"sweep {spec.sweep_id}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TimeRemainingColumn(), disable=not progress or not sys.stderr.isatty(), console=Console(stderr=True)) as bar:
        t = bar.add_task("tasks", total=len(futures))
        for fut in as_completed(futures):
            res = fut.result()
            keys.update(res.get("run_keys", {}).values())
            done += 1
            skipped += bool(res.get("skipped"))
            bar.update(t, advance=1)
    summary = {"sweep_id": spec.sweep_id, "tasks": len(jobs), "computed": done - skipped, "skipped": skipped,
               "stale_runs": len(stale_run_keys(store, spec, keys))}
    _record(store, spec, jobs, "complete", summary, sorted(keys))
    return summary


def finished_run_keys(store: Store, spec: SweepSpec, jobs: list[dict]) -> set[str] | None:
    """Every job's run keys if all their metrics are written already (a finished sweep run again), else ``None``.

    The same test each task makes before computing (:func:`radarflow.flows.runs.run_unit` with ``resume``),
    made up front: a finished sweep of 32 tasks took 34 s to skip them all, for the cluster and the Prefect
    server it started (outside review, 2026-12-21).
    """
    from radarflow.flows.runs import Unit, runs_written, unit_run_keys

    keys: set[str] = set()
    versions: dict[tuple, str] = {}
    for j in jobs:
        unit = Unit.from_dict(j["unit"])
        params = {k: v for k, v in j["params"].items() if k != "repeat"}
        cells = (unit.experiment, *unit.cells, *unit.background)
        if cells not in versions:
            versions[cells] = store.data_version(unit.experiment, list(unit.cells + unit.background))
        resolved = resolve_params(spec.algorithm, params).model_dump(mode="json")
        ks = unit_run_keys(store, spec.algorithm, unit, resolved, versions[cells])
        if not runs_written(store, spec.algorithm, ks, spec.sweep_id):
            return None
        keys.update(ks.values())
    return keys


def _nothing_left(store: Store, spec: SweepSpec, jobs: list[dict], keys: set[str]) -> dict:
    """A finished sweep run again: record it complete without starting a cluster or a flow run."""
    summary = {"sweep_id": spec.sweep_id, "tasks": len(jobs), "computed": 0, "skipped": len(jobs),
               "stale_runs": len(stale_run_keys(store, spec, keys))}
    _record(store, spec, jobs, "complete", summary, sorted(keys))
    return summary


def _shared_api_env() -> dict[str, str]:
    """``PREFECT_API_URL`` of this process's ephemeral Prefect API server, for the sweep's worker processes.

    Without a configured API URL every worker process would start its own ephemeral server (a uvicorn
    subprocess) on the same SQLite database as this process's: three servers per sweep, each seconds to
    start.  One clean-clone CI run (2026-12-21) hung in the rerun of a killed sweep, its tasks never
    reported complete, with those three servers up; that they caused it is not established.  Empty when
    a server is configured (``PREFECT_API_URL``) or ephemeral mode is off.
    """
    from prefect.settings import PREFECT_API_URL, PREFECT_SERVER_EPHEMERAL_ENABLED

    if PREFECT_API_URL.value() or not PREFECT_SERVER_EPHEMERAL_ENABLED.value():
        return {}
    from prefect.server.api.server import SubprocessASGIServer

    server = SubprocessASGIServer()  # port None: the instance this process's own Prefect client starts and uses
    server.start()
    return {"PREFECT_API_URL": server.api_url}


LOOPBACK_HTTP = "127.0.0.1:0"  # the LocalCluster's HTTP servers: loopback, any free port


def local_cluster(processes: bool = True):
    """The sweep's own LocalCluster: 2 single-threaded workers, every socket on loopback.

    The scheduler and the workers always run an HTTP server (/health, /json; the dashboard too
    when bokeh is installed): ``dashboard_address=None`` still binds it, on 0.0.0.0:8787 for the
    in-process cluster, so each is bound to a free loopback port.  ``env`` (set by each worker's
    nanny) exists for worker processes only.
    """
    from distributed import LocalCluster

    if processes:
        # a Ctrl-C ends the workers before they free their semaphores; the multiprocessing resource tracker
        # (started with the first worker, inheriting this environment) then frees them when the CLI exits,
        # and said so in a two-line UserWarning after the one-line "interrupted" message.  It is a notice
        # of clean-up done, not a fault, so that one message is filtered out (other warnings still show).
        quiet = "ignore:resource_tracker:UserWarning"
        if quiet not in os.environ.get("PYTHONWARNINGS", ""):
            os.environ["PYTHONWARNINGS"] = ",".join(filter(None, [os.environ.get("PYTHONWARNINGS"), quiet]))
    # distributed.batched logs only this below ERROR: "Batched Comm Closed" and a CommClosedError traceback, at
    # INFO, when the scheduler writes to a stream that closed in the teardown (see _cluster_logs_at_warning).
    # It is logged from the cluster's event loop even after close() has returned, so it is set here, for good.
    logging.getLogger("distributed.batched").setLevel(logging.WARNING)
    return LocalCluster(n_workers=2, threads_per_worker=1, processes=processes, dashboard_address=LOOPBACK_HTTP,
                        worker_dashboard_address=LOOPBACK_HTTP, silence_logs=logging.WARNING,
                        **({"env": {**_shared_api_env(), CODE_VERSION_ENV: code_version()}} if processes else {}))


def run_sweep(spec_path: str | Path, store_url: str, *, scheduler: str | None = None, resume: bool = True,
              progress: bool = True, processes: bool = True) -> dict:
    """Run a sweep once: validate, start (or join) a dask cluster, run the Prefect flow.

    Without ``scheduler`` a LocalCluster of 2 single-threaded workers is started for this call
    (worker processes by default; ``processes=False`` keeps them in-process, cheaper for scheduled runs).
    """
    from radarflow.flows.engine import check_scheduler
    from radarflow.flows.reaper import watch_children

    spec = load_spec(spec_path)
    preflight(Store(store_url), spec, spec_path)  # bad specs fail before any cluster starts
    # simulates what it needs, so a unit that cannot run fails here, in one line; the flow's own plan
    # (also what scheduled runs use) then finds every experiment cached and only lists the units
    jobs = plan(Store(store_url), spec)
    if resume and (done := finished_run_keys(Store(store_url), spec, jobs)) is not None:
        return _nothing_left(Store(store_url), spec, jobs, done)
    if scheduler is not None:
        check_scheduler(scheduler)
    watch_children()  # a `kill -9` of this process must not leave the ephemeral Prefect server running
    if scheduler is not None:
        return _sweep_flow_on(scheduler, spec_path, store_url, resume, progress)
    with _cluster_logs_at_warning():
        cluster = local_cluster(processes)
        try:
            return _sweep_flow_on(cluster.scheduler_address, spec_path, store_url, resume, progress)
        finally:
            # the flow has returned and every result is written; a worker still winding down (its Prefect or
            # numba threads) past the nanny's 4 s is killed, and that is harmless, so its WARNING is not
            # shown to the user (errors still are)
            nanny = logging.getLogger("distributed.nanny")
            level = nanny.level
            nanny.setLevel(logging.ERROR)
            try:
                cluster.close()
            finally:
                nanny.setLevel(level)


def _sweep_flow_on(scheduler: str, spec_path: str | Path, store_url: str, resume: bool, progress: bool) -> dict:
    from prefect_dask import DaskTaskRunner

    from radarflow.flows.engine import sweep_flow

    f = sweep_flow.with_options(task_runner=DaskTaskRunner(address=scheduler))
    return f(str(Path(spec_path).resolve()), store_url, resume, progress)


@contextlib.contextmanager
def _cluster_logs_at_warning():
    """The sweep's own cluster logs warnings and errors only, whoever configured logging, until it is closed.

    ``LocalCluster(silence_logs=WARNING)`` only raises the level of the handlers that distributed puts on its
    ``distributed`` logger, and it puts none there when the root logger already has one.  That is the case
    in the flow runs that ``sweep schedule`` serves (Prefect configures logging first): each scheduled run
    then logged some 50 INFO lines of the cluster starting and stopping, in many runs ending in a
    ``Batched Comm Closed ... CommClosedError`` traceback (outside review, 2026-12-22).  That traceback is an
    INFO record of a race inside distributed's own teardown (the scheduler still writes to a stream that a
    closing worker or the closed cluster has shut), after every result is written and after Prefect's task
    runner has closed the flow's client, so closing the client first does not avoid it; it is harmless.
    """
    logger = logging.getLogger("distributed")
    level = logger.level
    logger.setLevel(max(logger.getEffectiveLevel(), logging.WARNING))
    try:
        yield
    finally:
        logger.setLevel(level)
