"""A normal (non-editable) wheel carries the configs and the shipped policies, and finds them from any directory
(what Ray workers on other machines, and `pip install .` users, rely on)."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_wheel_carries_its_data_and_finds_it_from_anywhere(tmp_path: Path) -> None:
    dist = tmp_path / "dist"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "--no-build-isolation", "-q", "-w", str(dist)],
        check=True,
        capture_output=True,
        cwd=tmp_path,
    )
    (wheel,) = dist.glob("biped-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    configs = sorted(p.name for p in (ROOT / "src" / "biped" / "configs").glob("*.yaml"))
    models = sorted(p.name for p in (ROOT / "src" / "biped" / "models").glob("*.zip"))
    assert configs and models
    assert {f"biped/configs/{n}" for n in configs} <= names
    assert {f"biped/models/{n}" for n in models} <= names
    assert "biped/sweep/runner.py" in names and "biped/py.typed" in names

    site = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)],
        check=True,
        capture_output=True,
    )
    probe = (
        "import sys; sys.path.insert(0, sys.argv[1]); import biped, biped.paths as p; "
        "from biped.rl.config import config_for, init_model_path; "
        "assert p.PACKAGE_DIR.is_relative_to(sys.argv[1]), p.PACKAGE_DIR; "
        "cfg = config_for('ppo', None); assert cfg.env.task is not None; "
        "print(init_model_path('walk.zip').relative_to(sys.argv[1]))"
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    r = subprocess.run([sys.executable, "-I", "-c", probe, str(site)], capture_output=True, text=True, cwd=elsewhere)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "biped/models/walk.zip"
