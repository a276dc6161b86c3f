"""Shared pieces of the command line: options, error handling, output."""

from __future__ import annotations

import functools
import json
import os
import sys
from typing import Annotated, Any

import typer

from radarflow.catalog.storage import DEFAULT_STORE

StoreOpt = Annotated[
    str | None,
    typer.Option("--store", help="Store root (path or fsspec URL). Default: $RADARFLOW_STORE, else ./radarflow-data."),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print machine-readable JSON on stdout.")]
DebugOpt = Annotated[bool, typer.Option("--debug", help="Show full tracebacks instead of one-line errors.")]
SchedulerOpt = Annotated[
    str | None,
    typer.Option("--scheduler", help="Address of a running dask.distributed scheduler (tcp://host:port)."),
]


def store_root(store: str | None) -> str:
    """``--store`` > ``RADARFLOW_STORE`` > ``./radarflow-data`` (config is read only here, at the edge)."""
    return store or os.environ.get("RADARFLOW_STORE") or DEFAULT_STORE


def one_line(err: BaseException) -> str:
    text = str(err) or type(err).__name__
    if isinstance(err, KeyError) and err.args:
        text = str(err.args[0])
    return " ".join(part.strip() for part in text.splitlines() if part.strip())


EXPECTED: tuple[type[BaseException], ...] = (ValueError, KeyError, TypeError, FileNotFoundError, PermissionError)


def handle_errors(fn):
    """Expected errors become one line on stderr and exit code 2 (tracebacks with ``--debug``)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any):
        try:
            return fn(*args, **kwargs)
        except typer.Exit:
            raise
        except EXPECTED as e:
            if kwargs.get("debug"):
                raise
            typer.echo(f"radarflow: error: {one_line(e)}", err=True)
            if kwargs.get("json_out"):  # scripts get every problem (a ManifestError's line shows the first few)
                problems = getattr(e, "errors", None)
                problems = list(problems) if isinstance(problems, list) else [one_line(e)]
                typer.echo(json.dumps({"error": one_line(e), "problems": problems}))
            raise typer.Exit(2) from None

    return wrapper


def emit(obj: Any, as_json: bool, human: str | None = None) -> None:
    if as_json:
        typer.echo(json.dumps(obj, indent=1, sort_keys=True, default=str))
    else:
        typer.echo(human if human is not None else json.dumps(obj, indent=1, default=str))


def info(msg: str) -> None:
    """Progress/status text goes to stderr so that ``--json`` stdout stays clean."""
    print(msg, file=sys.stderr)
