"""``radarflow sweep run|schedule`` and ``radarflow server start``."""

from __future__ import annotations

import contextlib
import os
import sys
import threading
from pathlib import Path
from typing import Annotated

import typer

from radarflow.cli.common import DebugOpt, JsonOpt, SchedulerOpt, StoreOpt, emit, handle_errors, info, store_root

DEFAULT_API = "http://127.0.0.1:4200/api"


def register(app: typer.Typer) -> None:
    sweep_app = typer.Typer(help="Parameter sweeps on Prefect + Dask, once or on a schedule.", no_args_is_help=True)
    server_app = typer.Typer(help="A local Prefect server (needed for scheduled sweeps).", no_args_is_help=True)
    app.add_typer(sweep_app, name="sweep")
    app.add_typer(server_app, name="server")

    @sweep_app.command("run")
    @handle_errors
    def sweep_run(
        spec: Annotated[Path, typer.Argument(help="Sweep spec YAML (format: see the README, Sweeps).")],
        resume: Annotated[bool, typer.Option("--resume/--no-resume", help="Skip runs whose results exist.")] = True,
        scheduler: SchedulerOpt = None,
        store: StoreOpt = None,
        json_out: JsonOpt = False,
        debug: DebugOpt = False,
    ) -> None:
        """Run a sweep once: one Prefect flow run, tasks on dask.distributed, results to Parquet.

        Ctrl-C stops at once: every finished unit is kept (results are written atomically), and a rerun
        finishes the rest.
        """
        from radarflow.flows.sweeps import mark_interrupted, run_sweep

        with _stop_at_once_on_ctrl_c(lambda: mark_interrupted(spec, store_root(store))):
            summary = run_sweep(spec, store_root(store), scheduler=scheduler, resume=resume, progress=not json_out)
        emit(summary, json_out, f"sweep {summary['sweep_id']}: {summary['computed']} computed, {summary['skipped']} skipped, {summary['tasks']} tasks")
        if summary.get("stale_runs") and not json_out:
            sid = summary["sweep_id"]
            print(f"note: sweep {sid}'s results also hold {summary['stale_runs']} earlier runs (of an "
                  f"edited spec or scene file, or another code version); `results summary --sweep-id {sid}` and `plot cdf --sweep-id {sid}` "
                  f"show the current runs only, add --all-runs to pool them", file=sys.stderr)

    @sweep_app.command("schedule")
    @handle_errors
    def sweep_schedule(
        spec: Annotated[Path, typer.Argument(help="Sweep spec YAML.")],
        cron: Annotated[str | None, typer.Option("--cron", help="Cron expression, e.g. '0 2 * * *' (nightly at 02:00).")] = None,
        interval: Annotated[float | None, typer.Option("--interval", help="Run every SECONDS instead of a cron.")] = None,
        api_url: Annotated[str, typer.Option("--api-url", help="Prefect server API (from `radarflow server start`).")] = os.environ.get("PREFECT_API_URL") or DEFAULT_API,
        scheduler: SchedulerOpt = None,
        store: StoreOpt = None,
        debug: DebugOpt = False,
    ) -> None:
        """Serve a sweep on a schedule (blocks; Ctrl-C stops). Needs `radarflow server start` running.

        Without a server, use OS cron instead: `0 2 * * * radarflow sweep run SPEC.yaml --store PATH`.
        """
        if (cron is None) == (interval is None):
            raise ValueError("give exactly one of --cron EXPR or --interval SECONDS")
        if interval is not None and interval <= 0:
            raise ValueError(f"--interval {interval!r} must be positive")
        if cron is not None:
            import pydantic
            from prefect.client.schemas.schedules import CronSchedule

            try:
                CronSchedule(cron=cron)
            except pydantic.ValidationError:
                raise ValueError(f"--cron {cron!r} is not a cron expression; give 5 fields, minute hour day month "
                                 "weekday, e.g. '0 2 * * *' (nightly at 02:00)") from None
        from radarflow.catalog.store import Store
        from radarflow.flows.sweeps import load_spec, preflight

        preflight(Store(store_root(store)), load_spec(spec), spec)
        _check_server(api_url)
        os.environ["PREFECT_API_URL"] = api_url
        from radarflow.flows.engine import serve_sweep

        info(f"serving sweep {spec} on {api_url} ({'cron ' + cron if cron else f'every {interval:g} s'}); Ctrl-C stops")
        serve_sweep(str(spec), store_root(store), cron=cron, interval=interval, scheduler=scheduler)
        info("radarflow: schedule stopped; deployment paused")  # Prefect's serve returns on SIGTERM and SIGINT

    @server_app.command("start")
    @handle_errors
    def server_start(
        host: Annotated[str, typer.Option("--host", help="Bind address (loopback by default).")] = "127.0.0.1",
        port: Annotated[int, typer.Option("--port")] = 4200,
        debug: DebugOpt = False,
    ) -> None:
        """Run a real local Prefect server (SQLite under PREFECT_HOME) until Ctrl-C."""
        if host not in ("127.0.0.1", "localhost", "::1"):
            info(f"warning: binding the Prefect server to {host}; it has no authentication")
        import socket

        with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as sck:
            try:
                sck.bind((host, port))
            except OSError as e:
                raise ValueError(f"cannot listen on {host}:{port} ({e.strerror}); another server may hold it: "
                                 "pick another with --port and pass its URL to `sweep schedule --api-url`") from None
        env = {**os.environ, "PREFECT_SERVER_ANALYTICS_ENABLED": "false"}
        info(f"Prefect server on http://{host}:{port} (API http://{host}:{port}/api); Ctrl-C stops")
        cmd = [sys.executable, "-m", "prefect", "server", "start", "--host", host, "--port", str(port), "--no-ui"]
        # exec, not a child: a SIGTERM to this process (a service manager, `kill`) then stops the server
        # itself instead of leaving it running on the port
        os.execve(sys.executable, cmd, env)


@contextlib.contextmanager
def _stop_at_once_on_ctrl_c(record):
    """SIGINT/SIGTERM: record the sweep as interrupted, stop the children (dask workers, the ephemeral
    Prefect API server), exit 130, one line.

    Ctrl-C reaches the whole process group, so the ephemeral API server died with it and Prefect's own
    shutdown then retried the dead server for about 80 s, printing hundreds of connection errors.
    Nothing is lost by exiting at once: every result file and product is written atomically.
    """
    import signal

    def stop(signum, frame):  # noqa: ARG001
        import logging

        logging.getLogger("distributed").setLevel(logging.CRITICAL)  # the workers' removal is expected now
        try:
            record()
        except Exception:  # noqa: BLE001 - best effort; the exit must not wait on it
            pass
        import psutil

        for child in psutil.Process().children(recursive=True):
            try:
                child.terminate()
            except psutil.Error:
                pass
        print("radarflow: interrupted; finished units are kept, run the sweep again to finish it", file=sys.stderr,
              flush=True)
        os._exit(130)

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in before.items():
            signal.signal(sig, handler)


def _check_server(api_url: str) -> None:
    import urllib.error
    import urllib.request

    try:
        with urllib.request.urlopen(api_url.rstrip("/") + "/health", timeout=5) as r:  # noqa: S310 - user's own server URL
            r.read()
    except (urllib.error.URLError, OSError):
        raise ValueError(f"no Prefect server answers at {api_url}; start one with `radarflow server start`") from None
