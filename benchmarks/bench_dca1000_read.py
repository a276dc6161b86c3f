"""Benchmark: stream-read a ~2 GB DCA1000 capture block by block through the ti-dca1000 reader.

Generates the capture in a temporary folder (np.memmap, in a child process so
the mapping does not count towards this process's peak RSS), then measures in
the same run:

* ``cp`` of the same file (the simple reference),
* the reader: ``probe()`` then ``read()`` of ``--block-frames`` frames at a
  time into complex64 (what ingest does), MB/s of raw input.

Prints one JSON line; exits 1 when a target is missed (>= 100 MB/s raw input,
peak RSS <= 1 GB).  ``--headered`` benchmarks the packet-headered layout.

Usage: ``python benchmarks/bench_dca1000_read.py [--size-gb 2] [--block-frames 32] [--headered]``
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

N_SAMPLE, N_RX, N_TX, N_LOOP = 256, 4, 3, 64
FRAME_BYTES = N_SAMPLE * N_RX * N_TX * N_LOOP * 4  # 786 432 B


def generate(folder: Path, size_gb: float, headered: bool) -> tuple[Path, int]:
    """Write ``cap_Raw_0.bin`` + ``cap.mmwave.json``; returns (bin path, frames)."""
    from radarflow.catalog.formats.ti_json import Chirp, DeviceConfig, FrameConfig, Profile, write_mmwave_json

    n_frame = max(1, int(size_gb * 2**30) // FRAME_BYTES)
    prof = Profile(0, 77e9, 100e-6, 6e-6, 60e-6, 29.982e12, 0.0, N_SAMPLE, 10e6)
    chirps = [Chirp(c, c, 0, 0.0, 0.0, 0.0, 0.0, 1 << c) for c in range(N_TX)]
    dev = DeviceConfig(0, 0xF, 0x7, 2, 1, 0, 1, 0x3, {0: prof}, chirps, FrameConfig(n_frame, 0.04, 0, N_TX, N_LOOP))
    write_mmwave_json(folder / "cap.mmwave.json", [dev])
    path = folder / "cap_Raw_0.bin"
    code = (
        "import numpy as np, sys\n"
        "path, n_frame, fb, hdr = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])\n"
        "total = n_frame * fb\n"
        "pattern = (np.arange(1 << 20, dtype=np.int64) * 7919 % 4001 - 2000).astype(np.int16)\n"
        "if not hdr:\n"
        "    mm = np.memmap(path, np.int16, 'w+', shape=(total // 2,))\n"
        "    step = pattern.size\n"
        "    for i in range(0, mm.size, step):\n"
        "        n = min(step, mm.size - i); mm[i:i + n] = pattern[:n]\n"
        "    mm.flush(); del mm\n"
        "else:\n"
        "    P = 1456; n_pkt = -(-total // P); stride = 14 + P\n"
        "    size = (n_pkt - 1) * stride + 14 + (total - (n_pkt - 1) * P)\n"
        "    mm = np.memmap(path, np.uint8, 'w+', shape=(size,))\n"
        "    blk = 4096\n"
        "    for k0 in range(0, n_pkt - 1, blk):\n"
        "        k = np.arange(k0, min(k0 + blk, n_pkt - 1))\n"
        "        rows = mm[k[0] * stride:(k[-1] + 1) * stride].reshape(len(k), stride)\n"
        "        rows[:, 0:4] = (k + 1).astype('<u4').view(np.uint8).reshape(-1, 4)\n"
        "        rows[:, 4:8] = np.full(len(k), P, '<u4').view(np.uint8).reshape(-1, 4)\n"
        "        rows[:, 8:14] = (k * P).astype('<u8').view(np.uint8).reshape(-1, 8)[:, :6]\n"
        "        rows[:, 14:] = pattern.view(np.uint8)[:P]\n"
        "    k = n_pkt - 1; last = total - k * P; o = k * stride\n"
        "    mm[o:o + 4] = np.array([k + 1], '<u4').view(np.uint8); mm[o + 4:o + 8] = np.array([last], '<u4').view(np.uint8)\n"
        "    mm[o + 8:o + 14] = np.array([k * P], '<u8').view(np.uint8)[:6]; mm[o + 14:] = pattern.view(np.uint8)[:last]\n"
        "    mm.flush(); del mm\n"
    )
    subprocess.run([sys.executable, "-c", code, str(path), str(n_frame), str(FRAME_BYTES), str(int(headered))], check=True)
    return path, n_frame


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size-gb", type=float, default=2.0)
    ap.add_argument("--block-frames", type=int, default=32)
    ap.add_argument("--headered", action="store_true")
    ap.add_argument("--min-mb-s", type=float, default=100.0)
    ap.add_argument("--max-rss-gb", type=float, default=1.0)
    args = ap.parse_args()

    from radarflow.catalog.formats.dca1000 import Dca1000Reader
    from radarflow.schemas.manifest import Capture, Pose, Radar

    with tempfile.TemporaryDirectory(prefix="bench_dca1000_") as tmp:
        folder = Path(tmp)
        path, n_frame = generate(folder, args.size_gb, args.headered)
        size = path.stat().st_size

        t0 = time.perf_counter()
        subprocess.run(["cp", str(path), str(folder / "copy.bin")], check=True)
        t_cp = time.perf_counter() - t0
        (folder / "copy.bin").unlink()

        rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20  # KiB -> GiB
        cap = Capture(radar="r", pose=0, trial="t", format="ti-dca1000", path=path.name)
        radars = [Radar(name="r", model="ti-awr1843boost", poses=[Pose(x=0, y=0, yaw_deg=90)])]
        t0 = time.perf_counter()
        reader = Dca1000Reader(cap, folder, radars)
        (part,) = reader.probe()
        t_probe = time.perf_counter() - t0
        checksum = 0.0
        for start in range(0, part.n_frame, args.block_frames):
            block = reader.read(part, start, min(start + args.block_frames, part.n_frame))
            checksum += float(block[0, 0, 0, 0, 0].real)
        t_read = time.perf_counter() - t0
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
        assert part.n_frame == n_frame
        mb = size / 1e6
        res = {
            "benchmark": "dca1000_read",
            "headered": args.headered,
            "bytes": size,
            "frames": n_frame,
            "block_frames": args.block_frames,
            "probe_s": round(t_probe, 3),
            "read_s": round(t_read, 3),
            "read_mb_s": round(mb / t_read, 1),
            "cp_s": round(t_cp, 3),
            "cp_mb_s": round(mb / t_cp, 1),
            "read_over_cp_time": round(t_read / t_cp, 2),
            "peak_rss_gb": round(peak, 3),
            "rss_before_read_gb": round(rss0, 3),
            "targets": {"min_mb_s": args.min_mb_s, "max_rss_gb": args.max_rss_gb},
        }
        ok = res["read_mb_s"] >= args.min_mb_s and peak <= args.max_rss_gb
        res["ok"] = ok
        print(json.dumps(res))
        shutil.rmtree(folder, ignore_errors=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
