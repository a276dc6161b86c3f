"""``radarflow simulate`` and ``radarflow manifest init``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from radarflow.cli.common import DebugOpt, JsonOpt, emit, handle_errors, info


def register(app: typer.Typer) -> None:
    manifest_app = typer.Typer(help="Draft experiment manifests from folders of recordings.", no_args_is_help=True)
    app.add_typer(manifest_app, name="manifest")

    @app.command("simulate")
    @handle_errors
    def simulate(
        scenario: Annotated[str | None, typer.Argument(help="Scenario name (see --list).")] = None,
        out: Annotated[Path | None, typer.Option("--out", help="Folder for the raw files + experiment.yaml.")] = None,
        seed: Annotated[int, typer.Option("--seed")] = 0,
        set_: Annotated[list[str] | None, typer.Option("--set", help="key=value scenario override (repeatable).")] = None,
        list_: Annotated[bool, typer.Option("--list", help="List the scenarios and their options.")] = False,
        store: Annotated[str | None, typer.Option(
            "--store", help="Also ingest the simulated experiment into this store (path or fsspec URL), as "
            "`radarflow ingest` would; without it only the raw files are written.")] = None,
        json_out: JsonOpt = False,
        debug: DebugOpt = False,
    ) -> None:
        """Simulate a scenario with the physics simulator, writing the radars' real raw files + experiment.yaml.

        With `--store`, the files are then ingested through the same path as `radarflow ingest` (the store is
        not touched when the simulation or the ingest refuses).
        """
        from radarflow.flows.simulate import list_scenarios
        from radarflow.flows.simulate import simulate as run_sim
        from radarflow.ops.scenarios import parse_overrides

        if list_:
            scen = list_scenarios()
            rows = [{"name": s.name, "summary": s.summary, "options": s.options} for s in scen]
            human = "\n".join(f"{s.name:<22} {s.summary}" + "".join(f"\n{'':<24}--set {k}: {v}" for k, v in s.options.items()) for s in scen)
            emit(rows, json_out, human)
            return
        if scenario is None or out is None:
            raise ValueError("give a SCENARIO and --out DIR (or --list)")
        manifest = run_sim(scenario, out, seed=seed, overrides=parse_overrides(set_ or []))
        if store is None:
            emit({"scenario": scenario, "manifest": str(manifest)}, json_out,
                 f"wrote {manifest}; ingest it with: radarflow ingest {manifest}")
            return
        from radarflow.catalog.store import Store

        report = Store(store).ingest(manifest)
        for note in report.warnings:
            info(f"warning: {note}")
        emit({"scenario": scenario, "manifest": str(manifest), "experiment": report.experiment, "written": report.written,
              "skipped": report.skipped, "data_version": report.data_version, "warnings": report.warnings},
             json_out, f"wrote {manifest}; {report.message}")

    @manifest_app.command("init")
    @handle_errors
    def manifest_init(
        folder: Annotated[Path, typer.Argument(help="Folder of raw recordings.")],
        force: Annotated[bool, typer.Option("--force", help="Replace an existing experiment.yaml.")] = False,
        json_out: JsonOpt = False,
        debug: DebugOpt = False,
    ) -> None:
        """Scan recordings, detect formats, and write a draft experiment.yaml with the gaps marked FILL_ME."""
        from radarflow.catalog.scan import draft_manifest

        target = folder / "experiment.yaml"
        if target.exists() and not force:
            raise ValueError(f"{target} exists; pass --force to replace it")
        text, gaps = draft_manifest(folder)
        tmp = target.with_name(".experiment.yaml.tmp")
        tmp.write_text(text)
        tmp.replace(target)
        skipped = [ln[len("# NOTE: "):] for ln in text.splitlines() if ln.startswith("# NOTE: skipped")]
        human = f"wrote {target}" + (f"; fill in {len(gaps)} gap(s):\n  " + "\n  ".join(gaps) if gaps else "")
        if skipped:
            human += (f"\n{len(skipped)} file(s) or recording(s) left out of the draft (its '# NOTE: skipped' lines "
                      f"say why and what to run):\n  " + "\n  ".join(skipped[:5])
                      + (f"\n  ... and {len(skipped) - 5} more" if len(skipped) > 5 else ""))
        emit({"manifest": str(target), "gaps": gaps, "skipped": skipped}, json_out, human)
