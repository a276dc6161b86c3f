"""Shared pieces of the command line: options, error handling, output."""

from __future__ import annotations

import functools
import json
import os
import sys
from typing import Annotated, Any

import typer
from typer.core import TyperGroup

from radarflow.catalog.storage import DEFAULT_STORE

try:  # recent typer releases vendor click as ``typer._click``; older ones use click itself
    from typer._click import exceptions as click_errors
except ImportError:  # pragma: no cover - an older typer
    from click import exceptions as click_errors


def _flags_show_no_type() -> None:
    """typer 0.29 prints ``<bool>`` in the type column of every on/off flag (``--json <bool>``), which reads
    as if the flag took a value; show nothing there, as earlier releases did.  Only the help's rendering
    changes (``display_type_rich`` feeds nothing else); an older typer without it is left alone."""
    from typer import core

    option = getattr(core, "TyperOption", None)
    render = getattr(option, "display_type_rich", None)
    if render is None or getattr(render, "_radarflow", False):  # pragma: no cover - another typer
        return

    @functools.wraps(render)
    def display_type_rich(self, ctx):
        if getattr(self, "is_flag", False) and not getattr(self, "count", False):
            return None
        return render(self, ctx)

    display_type_rich._radarflow = True
    option.display_type_rich = display_type_rich


_flags_show_no_type()

StoreOpt = Annotated[
    str | None,
    typer.Option("--store", help="Store root (path or fsspec URL). Default: $RADARFLOW_STORE, else ./radarflow-data."),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print machine-readable JSON on stdout.")]
DebugOpt = Annotated[bool, typer.Option("--debug", help="Show full tracebacks instead of one-line errors.")]
CodeVersionOpt = Annotated[
    str | None,
    typer.Option("--code-version", help="Only the runs of this code version (`current`: this checkout's)."),
]
AllRunsOpt = Annotated[
    bool,
    typer.Option("--all-runs", help="With --sweep-id: also the runs of earlier specs, scene files or code versions; "
                 "by default only the runs of the sweep's latest complete run."),
]
SchedulerOpt = Annotated[
    str | None,
    typer.Option("--scheduler", help="Address of a running dask.distributed scheduler (tcp://host:port)."),
]


def store_root(store: str | None) -> str:
    """``--store`` > ``RADARFLOW_STORE`` > ``./radarflow-data`` (config is read only here, at the edge)."""
    return store or os.environ.get("RADARFLOW_STORE") or DEFAULT_STORE


def code_version_filter(value: str | None) -> str | None:
    """``--code-version``: ``current`` is this checkout's code version, any other value is taken as given."""
    if value != "current":
        return value
    from radarflow.catalog.version import code_version

    return code_version()


def one_line(err: BaseException) -> str:
    text = str(err) or type(err).__name__
    if isinstance(err, KeyError) and err.args:
        text = str(err.args[0])
    if isinstance(err, click_errors.ClickException):
        text = err.format_message()  # e.g. "Invalid value for 'algorithm': ..." rather than the bare detail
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


class OneLineUsageErrors(TyperGroup):
    """The root command group: a usage error (unknown command or option, bad or missing value) prints one line
    on stderr and exits 2, as SPEC section 5 asks, instead of typer's boxed usage panel.

    ``--help`` and a group called without arguments still print their help; everything else runs as before.
    """

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode: bool = True, **extra: Any):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        try:
            code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click_errors.NoArgsIsHelpError as e:  # the help is already printed
            sys.exit(e.exit_code)
        except click_errors.UsageError as e:
            path = e.ctx.command_path if e.ctx is not None else self._command_path(args, prog_name)
            typer.echo(f"radarflow: error: {one_line(e).rstrip('.')} (see {path} --help)", err=True)
            sys.exit(2)
        except click_errors.ClickException as e:
            typer.echo(f"radarflow: error: {one_line(e)}", err=True)
            sys.exit(e.exit_code)
        except typer.Abort:
            typer.echo("radarflow: aborted", err=True)
            sys.exit(1)
        # without standalone mode typer returns the exit code of a typer.Exit, else the command's return value
        sys.exit(code if isinstance(code, int) and not isinstance(code, bool) else 0)

    def _command_path(self, args: list[str] | None, prog_name: str | None) -> str:
        """``radarflow results summary`` from the arguments, for the errors that come without a context
        (e.g. an option given without its value)."""
        names, cmd = [prog_name or self.name or "radarflow"], self
        for arg in sys.argv[1:] if args is None else args:
            if arg.startswith("-"):
                continue
            cmd = getattr(cmd, "commands", {}).get(arg)
            if cmd is None:  # an argument, not a subcommand
                break
            names.append(arg)
        return " ".join(names)
