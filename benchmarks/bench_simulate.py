"""Benchmark: one 13-beam Hydra cascade capture (the paper's 10 frames x 64 chirps) simulated and written.

Target (issue 4): <= 10 s for scene -> paths -> IF signal -> noise -> ti-cascade files.
References measured in the same run: the numpy ``method="exact"`` channel
response of the same paths, and a plain ``ndarray.tofile`` of the same int16
bytes.  Prints one JSON line; exits 1 when the target is missed.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from radarflow.catalog.formats.base import ChirpParams
from radarflow.catalog.formats.cascade import write_cascade
from radarflow.ops.fmcw_sim import channel_response, simulate_radar
from radarflow.ops.scenario_tools import chirp_kwargs, polar
from radarflow.ops.scenarios_hydra import FIG17_SITES, HYDRA_CHIRP, RADAR, beam_weights, u_staircase
from radarflow.ops.scene import PointObject, Scene, build_arrays

TARGET_S = 10.0


def main() -> int:
    beams = list(np.arange(-60.0, 61.0, 10.0))
    scene = Scene(tuple(PointObject(f"c{i}", "cylinder", *polar(r, a), role="reflector") for i, (r, a) in
                        enumerate(FIG17_SITES[:4])) + (PointObject("h", "human", *polar(2.5, 90.0)),), 0.05)
    # warm-up (numba cache load / compile), not timed
    simulate_radar(build_arrays(scene), RADAR, HYDRA_CHIRP, beam_weights(beams[:1]), n_frames=1, n_chirps=1,
                   rng=np.random.default_rng(0))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        sa = build_arrays(scene, seed=0)
        cap = simulate_radar(sa, RADAR, HYDRA_CHIRP, beam_weights(beams), n_frames=10, n_chirps=64,
                             rng=np.random.default_rng(0))
        t_sim = time.perf_counter() - t0
        write_cascade(Path(tmp) / "cap", cap.iq, chirp=ChirpParams(**chirp_kwargs(HYDRA_CHIRP)), mode="beamforming",
                      beam_azimuth_deg=beams)
        t_total = time.perf_counter() - t0
        tx, rx = RADAR.elements()
        t1 = time.perf_counter()
        channel_response(cap.paths, tx[3:], rx, HYDRA_CHIRP, method="fast")
        t_fast = time.perf_counter() - t1
        t1 = time.perf_counter()
        channel_response(cap.paths, tx[3:], rx, HYDRA_CHIRP, method="exact")
        t_exact = time.perf_counter() - t1
        # a wall-rich scene (the U-shaped staircase of Fig. 10 with a person), same capture size; reported, not gated
        stair = Scene(u_staircase().objects + (PointObject("h", "human", 2.2, 1.2),), 0.05)
        t1 = time.perf_counter()
        cap2 = simulate_radar(build_arrays(stair, seed=0), RADAR, HYDRA_CHIRP, beam_weights(beams), n_frames=10,
                              n_chirps=64, rng=np.random.default_rng(0))
        write_cascade(Path(tmp) / "stair", cap2.iq, chirp=ChirpParams(**chirp_kwargs(HYDRA_CHIRP)),
                      mode="beamforming", beam_azimuth_deg=beams)
        t_stair = time.perf_counter() - t1
        n_stair = len(cap2.paths)
        del cap2
        raw = np.empty(cap.iq.shape + (2,), np.int16)
        t1 = time.perf_counter()
        raw[..., 0] = np.rint(cap.iq.real)
        raw[..., 1] = np.rint(cap.iq.imag)
        raw.tofile(Path(tmp) / "ref.bin")
        t_ref_write = time.perf_counter() - t1
    out = {
        "benchmark": "simulate_hydra_13_beams",
        "shape": list(cap.iq.shape),
        "n_paths": len(cap.paths),
        "bytes": int(cap.iq.size * 4),
        "simulate_s": round(t_sim, 3),
        "simulate_and_write_s": round(t_total, 3),
        "target_s": TARGET_S,
        "channel_fast_s": round(t_fast, 4),
        "channel_exact_s": round(t_exact, 4),
        "fast_speedup_vs_exact": round(t_exact / max(t_fast, 1e-9), 1),
        "plain_tofile_s": round(t_ref_write, 3),
        "staircase_simulate_and_write_s": round(t_stair, 3),
        "staircase_n_paths": n_stair,
        "ok": t_total <= TARGET_S,
    }
    print(json.dumps(out))
    return 0 if out["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
