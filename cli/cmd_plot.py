"""``radarflow plot capture|hydra|mpl|muldar|cdf``: PNG files."""

from __future__ import annotations

from pathlib import Path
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

OutOpt = Annotated[Path, typer.Option("--out", help="Folder for the PNG files.")]


def register(app: typer.Typer) -> None:
    plot_app = typer.Typer(help="Pictures: quick-looks, algorithm maps with truth, metric CDFs.", no_args_is_help=True)
    app.add_typer(plot_app, name="plot")

    @plot_app.command("capture")
    @handle_errors
    def capture(
        experiment: Annotated[str, typer.Option("--experiment", "-e")],
        radar: Annotated[str | None, typer.Option("--radar")] = None,
        pose: Annotated[int | None, typer.Option("--pose")] = None,
        orientation_deg: Annotated[float | None, typer.Option("--orientation-deg")] = None,
        trial: Annotated[str | None, typer.Option("--trial")] = None,
        out: OutOpt = Path("plots"),
        store: StoreOpt = None,
        json_out: JsonOpt = False,
        debug: DebugOpt = False,
    ) -> None:
        """Quick-look of one capture: range profile, range-Doppler, range-azimuth (FMCW) or range x slow time and
        the breathing-band variance profile (UWB). Unset selectors take the first captured cell."""
        from radarflow.catalog.store import Store
        from radarflow.flows.plots import plot_capture

        paths = plot_capture(Store(store_root(store)), experiment, out, radar=radar, pose=pose, orientation=orientation_deg, trial=trial)
        emit([str(p) for p in paths], json_out, "\n".join(map(str, paths)))

    def _product_cmd(alg: str):
        @handle_errors
        def cmd(
            experiment: Annotated[str, typer.Option("--experiment", "-e")],
            trial: Annotated[str | None, typer.Option("--trial")] = None,
            run_key: Annotated[str | None, typer.Option(
                "--run-key", help="Only this run (a run_key of the results tables); default: every run.")] = None,
            out: OutOpt = Path("plots"),
            store: StoreOpt = None,
            json_out: JsonOpt = False,
            debug: DebugOpt = False,
        ) -> None:
            from radarflow.catalog.store import Store
            from radarflow.flows.plots import plot_product

            paths = plot_product(Store(store_root(store)), alg, experiment, out, trial=trial, run_key=run_key)
            emit([str(p) for p in paths], json_out, "\n".join(map(str, paths)))

        cmd.__doc__ = f"The {alg} maps of a run in the global frame, with truth and the radar positions."
        return cmd

    for alg in ("hydra", "mpl", "muldar"):
        plot_app.command(alg)(_product_cmd(alg))

    @plot_app.command("cdf")
    @handle_errors
    def cdf(
        algorithm: Annotated[str, typer.Option("--algorithm", "-a", help="hydra | mpl | muldar")],
        metric: Annotated[str | None, typer.Option("--metric", help="Default: the algorithm's headline metric.")] = None,
        experiment: Annotated[str | None, typer.Option("--experiment", "-e")] = None,
        sweep_id: Annotated[str | None, typer.Option("--sweep-id", help="Only this results partition.")] = None,
        code_version: CodeVersionOpt = None,
        all_runs: AllRunsOpt = False,
        out: OutOpt = Path("plots"),
        store: StoreOpt = None,
        json_out: JsonOpt = False,
        debug: DebugOpt = False,
    ) -> None:
        """Empirical CDF of a metric per variant (like Hydra Fig. 13d, TTW Fig. 3).

        Runs of every code version are pooled unless `--code-version` picks one, and a sweep's runs of earlier
        specs, scene files or code versions are left out unless `--all-runs`, as in `results summary`.
        """
        from radarflow.catalog.store import Store
        from radarflow.flows.plots import plot_cdf

        path = plot_cdf(Store(store_root(store)), algorithm, out, metric=metric, experiment=experiment, sweep_id=sweep_id,
                        code_version=code_version_filter(code_version), all_runs=all_runs, note=info)
        emit(str(path), json_out, str(path))
