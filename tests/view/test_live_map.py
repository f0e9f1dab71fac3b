"""The live map on a real ``sitl-mock run``: headless chromium follows the fleet, then plays the
finished folder back; the same run's non-TTY terminal progress is read line by line.

One run serves the module (about 20 s on a loaded 2-core box): the page watches it live, and the
three tests judge what the page showed, the playback and the progress lines against the run
folder's own logs (the mock's truth and each companion's MQTT traffic log).
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import pytest

from companion.processes import tcp_accepts
from tests.view.browser import page_state, wait_for

MISSION = Path(__file__).with_name("live_chase.toml")
SYSIDS = (2, 3)
ROOT = Path(__file__).resolve().parents[2]
#: How long the harness may take to print the map's URL (broker, mock and view server start).
URL_TIMEOUT_S = 60.0
#: The whole run, with the companions' start and landing, on a loaded box.
RUN_TIMEOUT_S = 150.0
PROGRESS_LINE = re.compile(
    r"progress: uav (?P<sysid>\d+) step (?P<step>\S+) role (?P<role>\S+) planner (?P<planner>\S+)"
    r" dist (?P<dist>\S+) link (?P<link>.+) broker (?P<broker>.+)"
)


@dataclass
class LiveRun:
    """What the module's run left: its folder, its stderr, and what the page showed live."""

    out: Path
    stderr: str
    first: dict[str, Any]
    samples: list[dict[str, Any]]
    final: dict[str, Any]
    table_sysids: list[str]


def _wait_for_url(stderr_path: Path, proc: subprocess.Popen[bytes]) -> str:
    deadline = time.monotonic() + URL_TIMEOUT_S
    while time.monotonic() < deadline:
        found = re.search(r"live map: (http://\S+)", stderr_path.read_text(errors="replace"))
        if found:
            return found[1]
        if proc.poll() is not None:
            break
        time.sleep(0.1)
    raise AssertionError(f"no live map URL: {stderr_path.read_text(errors='replace')[-2000:]}")


def _moved(first: dict[str, Any], state: dict[str, Any]) -> bool:
    """Every tracker drawn, and a marker moved a cell since ``first``."""
    start = {t["sysid"]: (t["x"], t["y"]) for t in first["trackers"] if t["x"] is not None}
    now = {t["sysid"]: (t["x"], t["y"]) for t in state["trackers"] if t["x"] is not None}
    return len(now) == len(SYSIDS) and any(
        math.dist(start[s], now[s]) > 1.0 for s in start if s in now
    )


@pytest.fixture(scope="module")
def live_run(browser: Any, tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveRun]:
    out = tmp_path_factory.mktemp("live") / "run"
    logs = out.parent
    stderr_path = logs / "stderr.txt"
    command = [sys.executable, "-m", "sitl_mock", "run", str(MISSION), "--speed", "5"]
    command += ["--no-plot", "--out", str(out)]
    with (
        (logs / "stdout.txt").open("wb") as stdout,
        stderr_path.open("wb") as stderr,
        subprocess.Popen(command, stdout=stdout, stderr=stderr, cwd=ROOT) as proc,
    ):
        try:
            browser.get(_wait_for_url(stderr_path, proc))
            first = wait_for(browser, lambda s: any(t["x"] is not None for t in s["trackers"]))
            wait_for(browser, lambda s: _moved(first, s))  # the markers move
            samples = []
            shot_at = 0.0
            while proc.poll() is None:
                sample = page_state(browser)
                samples.append(sample)
                flying = sample["target"] and all(t["online"] for t in sample["trackers"])
                if flying and not sample["captures"] and time.monotonic() - shot_at > 1.0:
                    # the latest view of the chase in flight (overwritten until the capture)
                    browser.save_screenshot(str(out / "live-map.png"))
                    shot_at = time.monotonic()
                time.sleep(0.3)
            final = wait_for(browser, lambda s: bool(s["captures"]), timeout_s=10)
            table = browser.execute_script(
                "return [...document.querySelectorAll('#trackers tr')].map(r => r.dataset.sysid)"
            )
        finally:
            if proc.poll() is None:
                proc.kill()
        proc.wait(RUN_TIMEOUT_S)
    return LiveRun(out, stderr_path.read_text(errors="replace"), first, samples, final, table)


def _out_states(out: Path, sysid: int) -> list[dict[str, Any]]:
    """The state payloads tracker ``sysid`` published, from its own traffic log."""
    lines = (out / f"uav{sysid}" / f"mqtt-uav{sysid}.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in lines if line]
    return [
        r["payload"]
        for r in records
        if r.get("dir") == "out"
        and r["topic"].endswith("/state")
        and isinstance(r["payload"], dict)
    ]


def _truth_targets(out: Path) -> dict[int, tuple[float, float]]:
    lines = (out / "mock" / "truth.jsonl").read_text().splitlines()
    snapshots = [json.loads(x) for x in lines if '"snapshot"' in x]
    return {s["step"]: (s["target"]["x"], s["target"]["y"]) for s in snapshots}


@pytest.mark.integration
def test_the_live_map_shows_the_fleet_its_traffic_and_the_truth_describe(live_run: LiveRun) -> None:
    final, out = live_run.final, live_run.out
    assert sorted(t["sysid"] for t in final["trackers"]) == list(SYSIDS)
    assert sorted(live_run.table_sysids) == [str(s) for s in SYSIDS]  # the DOM's rows
    # the roles the page shows are the ones each tracker last published
    assert final["roles"] == {str(s): _out_states(out, s)[-1]["role"] for s in SYSIDS}
    # the target the page drew lies within a cell of the truth, at the step the page was at
    truth = _truth_targets(out)
    checked = 0
    for sample in live_run.samples:
        target, step = sample.get("target"), sample.get("step", 0)
        if target is None or step not in truth:
            continue
        centre = (target["x"] + 0.5, target["y"] + 0.5)
        # the sighting is at most a step old: the target moves 1 cell per step
        nearest = min(math.dist(centre, truth[k]) for k in (step - 1, step) if k in truth)
        assert nearest <= 1.0 + math.sqrt(0.5), (sample["target"], step, truth[step])
        checked += 1
    assert checked >= 3
    assert final["dropped"] == {}  # the fleet's own traffic is all well-formed
    assert (out / "live-map.png").stat().st_size > 10_000


@pytest.mark.integration
def test_a_finished_run_plays_back_with_the_capture_at_its_step(
    live_run: LiveRun, browser: Any
) -> None:
    result = json.loads((live_run.out / "result.json").read_text())
    assert result["outcome"] == "caught"
    own = {s: json.loads((live_run.out / f"uav{s}" / "result.json").read_text()) for s in SYSIDS}
    with subprocess.Popen(
        [sys.executable, "-m", "replay.cli", "view", str(live_run.out)],
        stdout=subprocess.PIPE,
        text=True,
    ) as viewer:
        try:
            assert viewer.stdout is not None
            url = viewer.stdout.readline().split()[-1]
            port = urlsplit(url).port
            browser.get(url)
            state = wait_for(browser, lambda s: s.get("mode") == "playback" and s["kept"] > 0)
            # every tracker that judged the capture its own says so (two may, in the same
            # step): each claim is shown at the step its companion recorded, the truth's
            # catcher among them
            captures = state["captures"]
            assert result["caught_by"] in [c["by"] for c in captures]
            for claim in captures:
                assert claim["step"] == own[claim["sysid"]]["caught_step"]
                assert abs(claim["step"] - result["caught_step"]) <= 2
            browser.execute_script("window.uavtrackView.seek(0)")
            assert page_state(browser)["captures"] == []
            browser.execute_script(f"window.uavtrackView.seek({state['kept']})")
            events = browser.execute_script(
                "return [...document.querySelectorAll('#events li[data-event=caught]')]"
                ".map(e => e.textContent)"
            )
            assert len(events) == len(captures)
            assert f"at step {captures[0]['step']}" in events[0]
        finally:
            viewer.terminate()
    # the server itself had the SIGTERM: nothing serves on after `replay view` is stopped
    assert port is not None
    assert not tcp_accepts(port), f"a server still serves {url} after its SIGTERM"


@pytest.mark.integration
def test_the_terminal_progress_of_a_run_without_a_tty_is_plain_lines(live_run: LiveRun) -> None:
    rows = [m.groupdict() for m in PROGRESS_LINE.finditer(live_run.stderr)]
    assert {int(r["sysid"]) for r in rows} == set(SYSIDS)
    for s in SYSIDS:
        steps = [int(r["step"]) for r in rows if int(r["sysid"]) == s and r["step"] != "-"]
        assert steps == sorted(steps)
        assert steps[-1] >= 3
        published = {p["role"] for p in _out_states(live_run.out, s)}
        roles = {r["role"] for r in rows if int(r["sysid"]) == s and r["role"] != "-"}
        assert roles <= published
    tracking = [r for r in rows if r["step"] != "-" and r["broker"].strip() != "offline"]
    assert tracking
    assert all(r["link"].strip() == "ok" for r in tracking[:2])
    assert "\x1b[" not in live_run.stderr  # no terminal control codes without a TTY
