"""``radarflow simulate``: run a scenario, write its raw files through the format writers and ``experiment.yaml``.

Thin wiring (no numerics): the scenario (:mod:`radarflow.ops.scenarios_hydra`,
:mod:`radarflow.ops.scenarios_muldar`, ...) returns the manifest and complex
ADC counts; this flow hands each capture to its raw-format writer (which
rounds and clips to int16), validates the manifest with
:func:`radarflow.schemas.manifest.parse_manifest` and writes it atomically
(temporary name + rename), so a folder with an ``experiment.yaml`` always
holds every raw file it names.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path
from typing import Any

import yaml

from radarflow.catalog.formats.base import ChirpParams
from radarflow.ops.scenarios import Scenario, SimulatedCapture, check_overrides, load_all
from radarflow.schemas.manifest import dump_manifest, parse_manifest
from radarflow.schemas.scene import parse_scene

MANIFEST_NAME = "experiment.yaml"


def list_scenarios() -> list[Scenario]:
    """Every registered :class:`~radarflow.ops.scenarios.Scenario` (``name``, ``summary``, ``options``), by name."""
    return sorted(load_all().values(), key=lambda s: s.name)


def _file_text(key: str, value: str) -> str:
    try:
        return Path(value).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        why = getattr(e, "strerror", None) or str(e)
        raise ValueError(f"--set {key}={value!r}: cannot read the file ({why}); give the path of a scene file "
                         f"(see docs/scenes.md)") from None


def file_digests(name: str, overrides: dict[str, str]) -> dict[str, str]:
    """sha256 of every file a scenario's ``--set`` options name (sweeps key their simulation cache on it, so an
    edited scene file is simulated again); empty for scenarios without file options."""
    scenario = load_all().get(name)
    if scenario is None:
        return {}
    return {k: hashlib.sha256(_file_text(k, overrides[k]).encode()).hexdigest()
            for k in scenario.file_options if k in overrides}


def resolve_files(scenario: Scenario, overrides: dict[str, str]) -> dict[str, Any]:
    """Overrides with every scene-file option read and parsed (the scenario gets the ``SceneSpec``; ops do no I/O)."""
    out: dict[str, Any] = dict(overrides)
    for key in scenario.file_options:
        if key in out:
            out[key] = parse_scene(_file_text(key, out[key]), source=str(out[key]))
    return out


def _chirp(kw: dict) -> ChirpParams:
    d = dict(kw)
    if isinstance(d.get("start_freq_hz"), list):
        d["start_freq_hz"] = tuple(d["start_freq_hz"])
    return ChirpParams(**d)


def write_capture(cap: SimulatedCapture, out: Path) -> list[Path]:
    """Write one simulated capture with its format's writer; returns the files written."""
    kw = dict(cap.writer_kwargs)
    target = out / cap.path
    if cap.format in ("xethru-datafloat", "xethru-baseband-iq"):
        from radarflow.catalog.formats import xethru

        writer = xethru.write_xethru_datafloat if cap.format == "xethru-datafloat" else xethru.write_xethru_baseband_iq
        return [writer(target, cap.arrays["frames"], **kw)]
    if "chirp" not in kw:
        raise ValueError(f"capture {cap.path!r} ({cap.format}): writer_kwargs need 'chirp'")
    chirp = _chirp(kw.pop("chirp"))
    if cap.format == "ti-cascade":
        from radarflow.catalog.formats.cascade import write_cascade

        return write_cascade(target, cap.arrays["iq"], chirp=chirp, **kw)
    if cap.format == "ti-dca1000":
        from radarflow.catalog.formats.dca1000 import write_dca1000

        return write_dca1000(target, cap.arrays["iq"], chirp=chirp, **kw)
    if cap.format == "muldar":
        from radarflow.catalog.formats.muldar import write_muldar

        by_idx = {int(k.split("_", 1)[1]): v for k, v in cap.arrays.items()}
        return write_muldar(target, by_idx, chirp=chirp, **kw)
    raise ValueError(f"capture {cap.path!r}: no writer for format {cap.format!r}; valid: ti-cascade, ti-dca1000, "
                     f"muldar, xethru-datafloat, xethru-baseband-iq")


def check_scenario(name: str, overrides: dict[str, str] | None = None) -> tuple[Scenario, dict[str, Any]]:
    """The scenario ``name`` and its overrides with scene files parsed; ``ValueError`` for an unknown
    scenario or option, or a bad scene file (nothing is simulated: sweeps check their specs with it)."""
    scenarios = load_all()
    if name not in scenarios:
        raise ValueError(f"unknown scenario {name!r}; valid: {', '.join(sorted(scenarios))}")
    scenario = scenarios[name]
    overrides = dict(overrides or {})
    check_overrides(scenario, overrides)
    return scenario, resolve_files(scenario, overrides)


def simulate(name: str, out: Path, *, seed: int = 0, overrides: dict[str, str] | None = None) -> Path:
    """Simulate scenario ``name`` into folder ``out``; returns the path of its ``experiment.yaml``.

    Parameters
    ----------
    name : str
        A scenario of :func:`list_scenarios` (SPEC section 6).
    out : Path
        Output folder (created); raw files go to the capture paths inside it.
    seed : int
        Seed of every random draw (noise, roughness, clock offsets): the same
        seed gives byte-identical files.
    overrides : dict, optional
        ``--set key=value`` pairs; unknown keys raise ``ValueError`` listing the valid ones.
    """
    scenario, resolved = check_scenario(name, overrides)
    exp = scenario.fn(int(seed), resolved)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    parse_manifest(exp.manifest, base=out)  # refuse before writing anything
    for cap in exp.captures:
        write_capture(cap, out)
    text = dump_manifest(exp.manifest)
    parse_manifest(yaml.safe_load(text), base=out)
    fd, tmp = tempfile.mkstemp(prefix=".experiment-", suffix=".yaml", dir=out)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, out / MANIFEST_NAME)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out / MANIFEST_NAME


__all__ = ["MANIFEST_NAME", "file_digests", "list_scenarios", "resolve_files", "simulate", "write_capture"]
