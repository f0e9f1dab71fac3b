"""The distribution: every package is listed, and a plain (non-editable) wheel install carries the
bundled missions, so ``companion --mock`` and ``sitl-mock sim <name>`` work outside the checkout."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _setuptools() -> dict[str, object]:
    with (ROOT / "pyproject.toml").open("rb") as f:
        tool: dict[str, object] = tomllib.load(f)["tool"]["setuptools"]
    return tool


def test_every_package_of_the_tree_is_listed() -> None:
    listed = set(_setuptools()["packages"])  # type: ignore[call-overload]
    found = {
        ".".join(init.parent.relative_to(ROOT).parts)
        for top in ("companion", "sitl_mock")
        for init in (ROOT / top).rglob("__init__.py")
    }
    assert listed == found | {"companion.missions"}
    assert _setuptools()["package-dir"] == {"companion.missions": "mission_configs"}


@pytest.mark.integration
def test_a_wheel_install_flies_the_bundled_missions(tmp_path: Path) -> None:
    dist = tmp_path / "dist"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(dist), str(ROOT)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = dist.glob("uavtrack-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {p.name for p in (ROOT / "mission_configs").iterdir() if p.suffix in (".toml", ".md")}
    assert {f"companion/missions/{n}" for n in shipped} <= names

    # A venv that sees the test environment's dependencies but gets uavtrack from the wheel.
    env_dir = tmp_path / "venv"
    venv.create(env_dir, system_site_packages=True, with_pip=True)
    bin_dir = env_dir / ("Scripts" if os.name == "nt" else "bin")
    python = bin_dir / "python"
    subprocess.run(
        [str(python), "-m", "pip", "install", "-q", "--no-deps", "--force-reinstall", str(wheel)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    probe = subprocess.run(
        [
            str(python),
            "-c",
            "import json, companion.cli as c;"
            "print(json.dumps([c.__file__, str(c.DEFAULT_MOCK_MISSION), c.DEFAULT_MOCK_MISSION.is_file()]))",
        ],
        cwd=elsewhere,
        env=env,
        check=True,
        capture_output=True,
        text=True,
        timeout=60,
    )
    module_file, default_mission, exists = json.loads(probe.stdout)
    assert Path(module_file).is_relative_to(env_dir), "the wheel's copy must be the one imported"
    assert Path(default_mission).is_relative_to(env_dir)
    assert exists
    sim = subprocess.run(
        [str(bin_dir / "sitl-mock"), "sim", "open_field", "--out", str(elsewhere / "run")],
        cwd=elsewhere,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert sim.returncode == 0, sim.stderr[-2000:]
    assert json.loads((elsewhere / "run" / "result.json").read_text())["outcome"] == "caught"
