"""The scenario library of ``radarflow simulate`` (SPEC section 6): registry and contract.

A scenario is a pure function ``(seed, overrides) -> SimulatedExperiment``: the
manifest (as a dict, paths relative to the output folder) plus, for every
capture, the complex baseband arrays and the parameters its format writer
needs.  ``radarflow.flows.simulate`` hands those to the raw-format writers, so
simulated captures travel the same ingest path as real ones.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class SimulatedCapture:
    """One raw capture to write: ``format`` and ``path`` as in the manifest entry.

    ``arrays`` holds the complex baseband (e.g. ``{"iq": ndarray}``; per radar for
    multi-radar formats) and ``writer_kwargs`` the writer's keyword arguments.
    """

    format: str
    path: str
    arrays: dict[str, np.ndarray]
    writer_kwargs: dict[str, Any] = field(default_factory=dict)


@dataclass
class SimulatedExperiment:
    manifest: dict
    captures: list[SimulatedCapture]


ScenarioFn = Callable[[int, dict[str, Any]], SimulatedExperiment]


@dataclass(frozen=True)
class Scenario:
    name: str
    summary: str
    fn: ScenarioFn
    options: dict[str, str] = field(default_factory=dict)  # --set key -> help text with default
    file_options: tuple[str, ...] = ()
    """``--set`` keys that name a scene file (:mod:`radarflow.schemas.scene`): ``radarflow.flows.simulate``
    reads and parses it (ops do no I/O) and hands the scenario the parsed ``SceneSpec`` under the same key."""


SCENARIOS: dict[str, Scenario] = {}


def register_scenario(name: str, summary: str, options: dict[str, str] | None = None, *,
                      file_options: tuple[str, ...] = ()):
    """Decorator: add a scenario function to :data:`SCENARIOS`."""

    def deco(fn: ScenarioFn) -> ScenarioFn:
        SCENARIOS[name] = Scenario(name, summary, fn, dict(options or {}), tuple(file_options))
        return fn

    return deco


def parse_overrides(pairs: list[str] | tuple[str, ...]) -> dict[str, str]:
    """``["people=4", "rotation=true"]`` -> dict; raises ValueError naming a bad pair."""
    out: dict[str, str] = {}
    for p in pairs:
        if "=" not in p:
            raise ValueError(f"--set {p!r}: expected key=value")
        k, v = p.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def check_overrides(scenario: Scenario, overrides: dict[str, str]) -> None:
    unknown = sorted(set(overrides) - set(scenario.options) - {"snr_db"})
    if unknown:
        valid = ", ".join(sorted(scenario.options)) or "none"
        raise ValueError(f"scenario {scenario.name!r} has no option {unknown[0]!r}; valid: {valid}")


def load_all() -> dict[str, Scenario]:
    """Import every scenario module so that it registers (modules named ``scenarios_*``)."""
    import importlib
    import pkgutil

    import radarflow.ops as ops_pkg

    for mod in pkgutil.iter_modules(ops_pkg.__path__):
        if mod.name.startswith("scenarios_"):
            importlib.import_module(f"radarflow.ops.{mod.name}")
    return SCENARIOS
