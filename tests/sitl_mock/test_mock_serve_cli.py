"""`sitl-mock serve` as a subprocess: start line, signals, mission end, run folder, errors."""

from __future__ import annotations

import ast
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from sitl_mock_testkit import REPO, free_udp_port, write_small_mission


def serve_cmd(*args: str | Path | int) -> list[str]:
    return [sys.executable, "-m", "sitl_mock", "serve", *map(str, args)]


@pytest.mark.integration
def test_serve_starts_prints_ports_and_stops_on_sigterm(tmp_path: Path) -> None:
    port = free_udp_port()
    out = tmp_path / "run"
    args = serve_cmd(
        write_small_mission(tmp_path, count=2),
        "--base-port",
        port - 1,
        "--out",
        out,
        "--speed",
        "2",
        "--gcs",
        "--gcs-port",
        port + 10,
    )
    with subprocess.Popen(
        args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO
    ) as proc:
        try:
            assert proc.stdout is not None
            assert proc.stderr is not None
            line = proc.stdout.readline()
            assert line.startswith("sitl-mock serve: mission small flavour px4 speed 2;"), line
            assert "sysid 2 127.0.0.1:" in line
            # one GCS port for every vehicle, as PX4 SITL
            assert f"-> {port} {port + 10}" in line
            assert f"-> {port + 1} {port + 10}" in line
            time.sleep(0.5)
            t0 = time.monotonic()
            proc.send_signal(signal.SIGTERM)
            code = proc.wait(timeout=5)
            assert time.monotonic() - t0 < 1.0
            assert proc.stderr.read() == ""
        finally:
            proc.kill()
    assert code == 0
    lines = [json.loads(s) for s in (out / "truth.jsonl").read_text().splitlines()]
    assert lines[-1]["type"] == "summary"
    assert lines[-1]["stopped_by_signal"] is True
    assert lines[-1]["outcome"] is None
    with np.load(out / "world.npz") as world:
        assert world["truth"].shape == (20, 30)
        assert world["truth"].dtype == bool
        assert world["truth"][2, 15]
        assert not world["truth"][2, 14]
        assert world["known"][2, 15]
        assert list(world["area_kinds"][:11]) == ["open"] * 10 + ["known"]
    stats = json.loads((out / "serve_stats.json").read_text())
    assert stats["final"] is True
    assert set(stats["vehicles"]) == {"2", "3"}


@pytest.mark.integration
def test_serve_ends_after_the_mission_and_a_grace_period(tmp_path: Path) -> None:
    port = free_udp_port()
    out = tmp_path / "run"
    mission = write_small_mission(tmp_path, target_speed=5.0)  # 19 cells: escapes in step 4
    t0 = time.monotonic()
    proc = subprocess.run(
        serve_cmd(
            mission,
            "--base-port",
            port - 1,
            "--out",
            out,
            "--speed",
            "10",
            "--target-starts",
            "immediately",
            "--grace-s",
            "0.3",
        ),
        capture_output=True,
        text=True,
        timeout=30,
        cwd=REPO,
    )
    assert proc.returncode == 0, proc.stderr
    assert time.monotonic() - t0 < 8
    assert "outcome escaped at step 4" in proc.stdout
    lines = [json.loads(s) for s in (out / "truth.jsonl").read_text().splitlines()]
    snaps = [x for x in lines if x["type"] == "snapshot"]
    assert [s["step"] for s in snaps] == [0, 1, 2, 3, 4]
    assert snaps[1]["target"]["x"] == pytest.approx(15.5)
    assert snaps[-1]["events"][0]["kind"] == "escaped"
    assert lines[-1]["outcome"] == "escaped"


@pytest.mark.integration
@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("[mission\nname=", "not valid TOML"),
        ("[mission]\nname = 'x'\nbogus = 1\n", "mission.bogus: unknown key"),
        (None, "cannot read mission file"),
    ],
    ids=["not-toml", "unknown-key", "missing-file"],
)
def test_config_errors_exit_2_with_one_line(
    tmp_path: Path, content: str | None, message: str
) -> None:
    path = tmp_path / "bad.toml"
    if content is not None:
        path.write_text(content)
    proc = subprocess.run(serve_cmd(path), capture_output=True, text=True, timeout=30, cwd=REPO)
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: ")
    assert message in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "Traceback" not in proc.stderr


@pytest.mark.integration
def test_unknown_param_is_a_config_error(tmp_path: Path) -> None:
    proc = subprocess.run(
        serve_cmd(write_small_mission(tmp_path), "--param", "NOPE=1"),
        capture_output=True,
        text=True,
        timeout=30,
        cwd=REPO,
        env={**os.environ},
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: command line: --param:")


def test_sitl_mock_imports_only_companion_core() -> None:
    forbidden = ("companion.protocol", "companion.adapters", "companion.app", "companion.cli")
    offenders = []
    for path in sorted((REPO / "sitl_mock").rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            for name in names:
                if name == "companion" or name.startswith(forbidden):
                    offenders.append(f"{path.name}: {name}")
    assert offenders == []
