"""Guard rail for the root-folder -> radarflow.* mapping: build the wheel, install it, import every module."""

import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ["schemas", "catalog", "ops", "flows", "cli"]


def test_wheel_installs_and_imports_every_module(tmp_path):
    dist = tmp_path / "dist"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(dist), str(ROOT)], check=True, timeout=600
    )
    wheel = next(dist.glob("radarflow-*.whl"))
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    py = env_dir / "bin" / "python"
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], capture_output=True, text=True, check=True).stdout.strip()
    # third-party dependencies come from the test venv (a plain path entry: its .pth files, and
    # with them the editable radarflow, are NOT activated), radarflow itself from the wheel
    (Path(site) / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)], check=True, timeout=300)
    modules = [f"radarflow.{p.parent.relative_to(ROOT).as_posix().replace('/', '.')}" if p.name == "__init__.py" else
               f"radarflow.{p.relative_to(ROOT).with_suffix('').as_posix().replace('/', '.')}"
               for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")]
    code = (
        "import importlib, sys\n"
        f"mods = {sorted(set(modules))!r}\n"
        "for m in mods:\n"
        "    mod = importlib.import_module(m)\n"
        f"    assert {str(ROOT)!r} not in (mod.__file__ or ''), (m, mod.__file__)\n"
        "print(len(mods))\n"
    )
    out = subprocess.run([str(py), "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert int(out.stdout.strip()) == len(set(modules))
    cli = subprocess.run([str(env_dir / "bin" / "radarflow"), "--help"], capture_output=True, text=True, timeout=120)
    assert cli.returncode == 0 and "ingest" in cli.stdout
