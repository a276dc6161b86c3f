"""Concurrent ingests into one local store (issue 9, item 4: the ingest half).

* Two ingests of DIFFERENT experiments started together (two real
  ``radarflow ingest`` processes) both complete and both open with their data.
* The SAME experiment ingested twice at once ends with one complete copy: each
  process either wins, or finds the work done (exit 0), or loses the
  per-experiment lock and says so in one line (exit 2); never corruption.  The
  final store equals a clean single ingest, file for file (provenance
  timestamps aside).  Rounds run side by side, each in its own store.
* The lock itself, deterministically: a live holder makes a second ingest fail
  with one line and leaves the store untouched; a dead holder's lock is broken.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from radarflow.catalog.store import Store
from radarflow.schemas.datasets import build_fmcw, validate

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "catalog"))
from helpers_native import spec_uwb, write_native_experiment  # noqa: E402

ROUNDS = 2
LOSER = "is being written by another process"


def normalised(root: Path) -> dict[str, object]:
    """Every file below ``root``, with the ingest's provenance stamps taken out.

    Ledger cell entries and the experiment group's ``source`` attribute carry
    the wall-clock time of the ingest (``ingested_utc``); ``source`` also holds
    ``code_version``, which reads git with a timeout and so may differ between
    processes on a busy machine.  Everything else must match byte for byte.
    """
    out: dict[str, object] = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        if p.is_dir():
            out[rel] = None
            continue
        parts = rel.split("/")
        if parts[0] == "ledger" and len(parts) == 4 and parts[2] == "cells":
            entry = json.loads(p.read_text())
            entry.pop("ingested_utc")
            out[rel] = entry
        elif parts[0] == "experiments" and len(parts) == 3 and parts[2] == "zarr.json":
            meta = json.loads(p.read_text())
            source = json.loads(meta["attributes"]["source"])
            source.pop("ingested_utc")
            source.pop("code_version")
            meta["attributes"]["source"] = source
            out[rel] = meta
        else:
            out[rel] = p.read_bytes()
    return out


def _finish(p: subprocess.Popen) -> tuple[int, str, str]:
    out, err = p.communicate(timeout=300)
    return p.returncode, out, err


def test_two_different_experiments_at_once(tmp_path, spawn):
    a = spec_uwb(experiment="conc-a", n_slow=60)
    b = build_fmcw(experiment="conc-b", trials=("t000", "t001"), n_frame=6)
    ma = write_native_experiment(tmp_path / "a", a, "conc-a")
    mb = write_native_experiment(tmp_path / "b", b, "conc-b")
    store = tmp_path / "store"
    procs = [spawn("ingest", m, "--store", store, "--json") for m in (ma, mb)]
    results = [_finish(p) for p in procs]
    for rc, out, err in results:
        assert rc == 0, err
        assert json.loads(out)["skipped"] == []
    s = Store(store)
    assert sorted(s.experiments()) == ["conc-a", "conc-b"]
    for name, src in (("conc-a", a), ("conc-b", b)):
        got = s.open(name)
        validate(got, check_values=True)
        np.testing.assert_array_equal(got["iq"].values, src["iq"].values)
        assert bool(got["captured"].values.all())
        assert len(s.ledger(name)) == int(src["captured"].values.sum())


def test_same_experiment_twice_at_once_ends_as_one_clean_copy(tmp_path, spawn):
    src = spec_uwb(experiment="conc-same", n_pose=3, n_slow=80)
    manifest = write_native_experiment(tmp_path / "exp", src, "conc-same")
    clean = tmp_path / "clean"
    Store(clean).ingest(manifest)
    want = normalised(clean)

    stores = [tmp_path / f"store{k}" for k in range(ROUNDS)]
    procs = [[spawn("ingest", manifest, "--store", st) for _ in range(2)] for st in stores]
    outcomes = []
    for st, pair in zip(stores, procs):
        results = [_finish(p) for p in pair]
        codes = sorted(rc for rc, _, _ in results)
        assert codes in ([0, 0], [0, 2]), results
        for rc, out, err in results:
            lines = [ln for ln in err.splitlines() if ln.strip()]
            if rc == 2:  # the loser: one clear line naming the experiment, no traceback
                assert len(lines) == 1 and LOSER in lines[0] and "'conc-same'" in lines[0], err
            else:
                assert "Traceback" not in err and lines == [], err
                assert "conc-same: " in out
        outcomes.append(tuple(codes))
        got_files = normalised(st)
        diff = sorted(k for k in set(got_files) | set(want) if got_files.get(k, "<absent>") != want.get(k, "<absent>"))
        assert diff == [], f"{st.name} differs from a clean single ingest in {diff}: {results}"
        assert not (st / "locks" / "conc-same.lock").exists()
        got = Store(st).open("conc-same")
        np.testing.assert_array_equal(got["iq"].values, src["iq"].values)
    assert len(outcomes) == ROUNDS
    print("same-experiment outcomes (exit codes per round):", outcomes)


def test_live_lock_holder_refuses_a_second_ingest(tmp_path, cli, snapshot):
    manifest = write_native_experiment(tmp_path / "exp", spec_uwb(experiment="locked"), "locked")
    store = tmp_path / "store"
    Store(store).ingest(manifest)
    lock = store / "locks" / "locked.lock"
    lock.write_text(str(os.getpid()))  # this (live) process holds the lock
    before = snapshot(store)
    r = cli("ingest", manifest, "--store", store, "--overwrite")
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.exit_code == 2 and len(lines) == 1, r.output
    assert f"experiment 'locked' {LOSER} (pid {os.getpid()})" in lines[0]
    assert snapshot(store) == before


def test_dead_holders_lock_is_broken(tmp_path, cli):
    manifest = write_native_experiment(tmp_path / "exp", spec_uwb(experiment="stale"), "stale")
    store = tmp_path / "store"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (store / "locks").mkdir(parents=True)
    (store / "locks" / "stale.lock").write_text(str(dead.pid))
    r = cli("ingest", manifest, "--store", store)
    assert r.exit_code == 0, r.output
    assert Store(store).experiments() == ["stale"]
    assert not (store / "locks" / "stale.lock").exists()
