"""The ``radarflow`` command line (SPEC section 5): a thin Typer shell over catalog and flows."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from radarflow.cli.common import DebugOpt, JsonOpt, OneLineUsageErrors, StoreOpt, emit, handle_errors, info, store_root
from radarflow.flows import prefect_offline_defaults

app = typer.Typer(
    name="radarflow",
    cls=OneLineUsageErrors,
    help="Batch dataflow for radar sensing research: ingest raw captures, run Hydra / MPL / MULDAR, sweep, query.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
catalog_app = typer.Typer(help="List, show and delete experiments in the store.", no_args_is_help=True)
app.add_typer(catalog_app, name="catalog")


def _version_callback(value: bool) -> None:
    if value:
        from importlib.metadata import PackageNotFoundError, version

        from radarflow.catalog.version import code_version

        typer.echo(f"radarflow {code_version()}")
        for dep in ("numpy", "scipy", "xarray", "zarr", "dask", "distributed", "numba", "prefect", "pyarrow", "duckdb", "typer"):
            try:
                typer.echo(f"  {dep} {version(dep)}")
            except PackageNotFoundError:
                typer.echo(f"  {dep} (not installed)")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=_version_callback, is_eager=True, help="Show versions and exit.")
    ] = False,
) -> None:
    """radarflow: raw radar captures -> zarr store -> imaging ops -> Parquet metrics."""
    prefect_offline_defaults()


@app.command()
@handle_errors
def ingest(
    manifest: Annotated[Path, typer.Argument(help="experiment.yaml (or the folder holding it).")],
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace an existing experiment of that name.")] = False,
    store: StoreOpt = None,
    json_out: JsonOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Validate a manifest and every raw file, then ingest the captures (atomic per cell, idempotent)."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from radarflow.catalog.store import Store

    s = Store(store_root(store))
    with Progress(
        TextColumn("ingest {task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
        transient=True, disable=json_out or not sys.stderr.isatty(), console=Console(stderr=True),
    ) as bar:
        task = bar.add_task("cells", total=None)

        def progress(key: str, done: int, total: int) -> None:
            bar.update(task, completed=done, total=total, description=key)

        report = s.ingest(manifest, overwrite=overwrite, progress=progress)
    for note in report.warnings:
        info(f"warning: {note}")
    emit(
        {"experiment": report.experiment, "written": report.written, "skipped": report.skipped, "data_version": report.data_version,
         "warnings": report.warnings},
        json_out,
        report.message,
    )


@app.command()
@handle_errors
def export(
    experiment: Annotated[str, typer.Argument(help="Experiment name.")],
    out: Annotated[Path, typer.Option("--out", help="Target: a .zarr folder or a .zip file.")],
    store: StoreOpt = None,
    json_out: JsonOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Export an experiment (data, coords, truth, attrs) for another lab; ingest it with `format: native`."""
    from radarflow.catalog.store import Store

    path = Store(store_root(store)).export(experiment, out)
    emit({"experiment": experiment, "out": str(path)}, json_out, f"exported {experiment} to {path}")


@catalog_app.command("list")
@handle_errors
def catalog_list(store: StoreOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False) -> None:
    """List the experiments in the store with their kind and captured cells."""
    from radarflow.catalog.store import Store

    s = Store(store_root(store))
    rows = []
    for name in s.experiments():
        ds = s.open(name)
        cap = ds["captured"].values
        rows.append({"experiment": name, "kind": ds.attrs.get("kind"), "captured": int(cap.sum()), "cells": int(cap.size)})
    human = "\n".join(f"{r['experiment']:<40} {r['kind']:<5} {r['captured']}/{r['cells']} cells" for r in rows)
    emit(rows, json_out, human or f"(no experiments in {s.loc.url})")


@catalog_app.command("show")
@handle_errors
def catalog_show(
    experiment: Annotated[str, typer.Argument(help="Experiment name.")],
    store: StoreOpt = None,
    json_out: JsonOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Show an experiment's dims, variables, captured cells, truth and provenance."""
    from radarflow.catalog.store import Store

    info_ = Store(store_root(store)).show(experiment)
    if json_out:
        emit(info_, True)
        return
    lines = [f"{experiment}  ({info_['schema']}, {info_['n_captured']}/{info_['n_cells']} cells captured)"]
    lines.append("dims: " + ", ".join(f"{k}={v}" for k, v in info_["dims"].items()))
    lines.append("variables: " + ", ".join(info_["variables"]))
    for c in info_["captured"]:
        lines.append(f"  radar={c['radar']} pose={c['pose']} orientation_deg={c['orientation_deg']:g} trial={c['trial']}")
    lines.append(f"truth: {sum(len(t['objects']) for t in info_['truth'])} object(s) in {len(info_['truth'])} trial(s)")
    lines.append(f"data_version: {info_['data_version']}")
    emit(info_, False, "\n".join(lines))


@catalog_app.command("delete")
@handle_errors
def catalog_delete(
    experiment: Annotated[str, typer.Argument(help="Experiment name.")],
    yes: Annotated[bool, typer.Option("--yes", "-y", help="Do not ask for confirmation.")] = False,
    store: StoreOpt = None,
    json_out: JsonOpt = False,
    debug: DebugOpt = False,
) -> None:
    """Delete an experiment, its products and its ledger."""
    from radarflow.catalog.store import Store

    s = Store(store_root(store))
    s.require(experiment)  # an unknown name fails before asking
    if not yes:
        if not sys.stdin.isatty():
            raise ValueError(f"catalog delete: no terminal to confirm on; pass --yes to delete {experiment!r}")
        if not typer.confirm(f"delete experiment {experiment!r} from {s.loc.url}?"):
            raise typer.Exit(1)
    s.delete(experiment)
    emit({"deleted": experiment}, json_out, f"deleted {experiment}")


def _register_optional() -> None:
    """Attach the command groups of the flows (each module adds its commands to ``app``)."""
    import importlib
    import pkgutil

    import radarflow.cli as pkg

    for mod in pkgutil.iter_modules(pkg.__path__):
        if mod.name.startswith("cmd_"):
            importlib.import_module(f"radarflow.cli.{mod.name}").register(app)


_register_optional()


def main() -> None:
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
