"""`sitl-mock check`: passes on the folders the writers produce, fails on each broken promise."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from companion.core.mission_loader import load_mission
from companion.core.result import RunResult, RunTimings
from sitl_mock.check import check_run
from sitl_mock.check_report import LIVE_LATE_CAPTURE_STEPS, LIVE_STEP_TOLERANCE, Report
from sitl_mock.cli import main
from sitl_mock.harness_result import result_from_truth
from sitl_mock.lockstep import LockstepRun, run_lockstep, write_run

Edit = Callable[[Path], None]


def _failed(report: Report) -> set[str]:
    return {c.name for c in report.checks if c.status == "FAIL"}


def _lines(report: Report) -> list[str]:
    return [c.line() for c in report.checks]


def _edit_result(change: Callable[[dict[str, Any]], None], where: str = "") -> Edit:
    def edit(folder: Path) -> None:
        path = folder / where / "result.json"
        data = json.loads(path.read_text())
        change(data)
        path.write_text(json.dumps(data, indent=1))

    return edit


def _delete(name: str) -> Edit:
    def edit(folder: Path) -> None:
        (folder / name).unlink()

    return edit


# -- lockstep ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def lockstep_source(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("lockstep") / "open_field"
    write_run(run_lockstep(load_mission("open_field"), record_ticks=True), out)
    return out


@pytest.fixture
def lockstep_folder(lockstep_source: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(lockstep_source, tmp_path / "run"))


def test_a_fresh_lockstep_folder_passes_every_check(lockstep_folder: Path) -> None:
    report = check_run(lockstep_folder)
    assert [c.status for c in report.checks] == ["PASS"] * len(report.checks), _lines(report)
    names = {c.name for c in report.checks}
    assert {"schema", "files", "tracks", "capture", "end", "ticks"} <= names


def _shift_target(data: dict[str, Any]) -> None:
    x, y = data["target_track"][3]
    data["target_track"][3] = [x, y + 5]


def _drop_first_tick(folder: Path) -> None:
    path = folder / "ticks.jsonl"
    path.write_text("".join(path.read_text().splitlines(keepends=True)[1:]))


def _meet_early(data: dict[str, Any]) -> None:
    data["uavs"]["2"]["track"][2] = data["target_track"][2]


BROKEN_LOCKSTEP: list[tuple[str, Edit, str]] = [
    ("track-of-steps-points", _edit_result(lambda d: d["uavs"]["2"]["track"].pop()), "tracks"),
    ("target-track-of-steps-points", _edit_result(lambda d: d["target_track"].pop()), "tracks"),
    ("caught-step-with-no-capture", _edit_result(lambda d: d.update(caught_step=0)), "capture"),
    (
        "caught-step-beyond-the-steps",
        _edit_result(lambda d: d.update(caught_step=d["steps"] + 1)),
        "capture",
    ),
    ("caught-without-catcher", _edit_result(lambda d: d.update(caught_by=None)), "capture"),
    ("earlier-capture", _edit_result(_meet_early), "no earlier capture"),
    ("wall-time-in-result", _edit_result(lambda d: d.update(wall_time_s=0.2)), "deterministic"),
    ("unknown-key", _edit_result(lambda d: d.update(note="x")), "schema"),
    ("missing-world", _delete("world.npz"), "files"),
    ("missing-plot", _delete("trajectories.png"), "files"),
    ("missing-timings", _delete("timings.json"), "files"),
    ("final-distance", _edit_result(lambda d: d.update(final_distance_cells=3.0)), "figures"),
    (
        "planners-never-ran",
        _edit_result(lambda d: d["uavs"]["2"].update(planner_ticks={}, roles={})),
        "figures",
    ),
    (
        "timeout-before-max-steps",
        _edit_result(lambda d: d.update(outcome="timeout", caught_step=None, caught_by=None)),
        "end",
    ),
    (
        "escaped-mid-route",
        _edit_result(lambda d: d.update(outcome="escaped", caught_step=None, caught_by=None)),
        "end",
    ),
    ("target-off-its-route", _edit_result(_shift_target), "end"),
    ("ticks-out-of-step", _drop_first_tick, "ticks"),
]


@pytest.mark.parametrize(
    ("edit", "check"),
    [(e, c) for _, e, c in BROKEN_LOCKSTEP],
    ids=[name for name, _, _ in BROKEN_LOCKSTEP],
)
def test_a_broken_lockstep_folder_fails_the_check_that_owns_the_defect(
    lockstep_folder: Path, edit: Edit, check: str
) -> None:
    edit(lockstep_folder)
    report = check_run(lockstep_folder)
    assert not report.passed
    assert check in _failed(report), _lines(report)


def test_no_plot_drops_only_the_plot_from_the_manifest(lockstep_folder: Path) -> None:
    (lockstep_folder / "trajectories.png").unlink()
    assert check_run(lockstep_folder, plot=False).passed
    (lockstep_folder / "world.npz").unlink()
    assert "files" in _failed(check_run(lockstep_folder, plot=False))


# -- harness ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def fleet_run() -> LockstepRun:
    return run_lockstep(load_mission("open_3uav"))


def _write_harness(run: LockstepRun, out: Path) -> RunResult:
    """A `sitl-mock run` folder whose truth and companions are the lockstep run's."""
    r = run.result
    write_run(run, out / "mock", plot=False)
    mock = out / "mock"
    (mock / "result.json").unlink()
    (mock / "timings.json").unlink()
    snapshots = [
        {
            "type": "snapshot",
            "step": k,
            "target": {"x": r.target_track[k][0], "y": r.target_track[k][1], "finished": False},
            "vehicles": {
                s: {"x": u.track[k][0], "y": u.track[k][1], "active": True, "crashed": False}
                for s, u in r.uavs.items()
            },
        }
        for k in range(r.steps + 1)
    ]
    events = [{"kind": "caught", "step": r.caught_step, "sysid": r.caught_by}]
    summary = {
        "type": "summary",
        "outcome": r.outcome,
        "steps": r.steps,
        "events": events if r.outcome == "caught" else [],
        "vehicles": {s: {"collisions": 0} for s in r.uavs},
    }
    lines = [json.dumps(x) for x in [*snapshots, summary]]
    (mock / "truth.jsonl").write_text("\n".join(lines) + "\n")
    (mock / "autopilot.jsonl").write_text("")
    (mock / "serve_stats.json").write_text("{}")
    companions: dict[int, RunResult] = {}
    for s, uav in r.uavs.items():
        own = r.model_copy(
            update={
                "mode": "live",
                "uavs": {s: uav.model_copy(update={"vt_followed_ticks": int(s)})},
                "options": {"sysid": int(s)},
            }
        )
        (out / f"uav{s}").mkdir()
        (out / f"uav{s}" / "result.json").write_text(own.to_json())
        (out / f"companion-{s}.log").write_text("")
        companions[int(s)] = own
    # The truth knows nothing of planners: the merge must bring them in.
    bare = {s: c.model_copy(update={"uavs": {}}) for s, c in companions.items()}
    assert all(
        not u.planner_ticks for u in result_from_truth(run.mission, mock, bare).uavs.values()
    )
    result = result_from_truth(run.mission, mock, companions)
    (out / "result.json").write_text(result.to_json())
    (out / "timings.json").write_text(RunTimings(wall_time_s=1.0).to_json())
    shutil.copy(mock / "world.npz", out / "world.npz")
    return result


@pytest.fixture
def harness_folder(fleet_run: LockstepRun, tmp_path: Path) -> Path:
    _write_harness(fleet_run, tmp_path / "run")
    return tmp_path / "run"


def test_the_harness_result_merges_what_the_companions_knew(
    fleet_run: LockstepRun, tmp_path: Path
) -> None:
    result = _write_harness(fleet_run, tmp_path / "run")
    assert result.options == {
        "source": "sitl-mock truth.jsonl",
        "proximity": {"near_misses": 0, "uav_collisions": 0, "fence_breaches": 0},
    }
    for s, uav in result.uavs.items():
        assert uav.planner_ticks == fleet_run.result.uavs[s].planner_ticks != {}
        assert uav.roles == fleet_run.result.uavs[s].roles
        assert uav.vt_followed_ticks == int(s)
        assert uav.track == fleet_run.result.uavs[s].track
    assert (result.caught_step, result.caught_by) == (
        fleet_run.result.caught_step,
        fleet_run.result.caught_by,
    )


def test_a_harness_folder_passes_every_check(harness_folder: Path) -> None:
    report = check_run(harness_folder, plot=False)
    assert report.passed, _lines(report)
    assert {"truth", "companions", "no earlier capture"} <= {c.name for c in report.checks}


def _more_roles(extra: int) -> Callable[[dict[str, Any]], None]:
    def add(data: dict[str, Any]) -> None:
        roles = data["uavs"]["3"]["roles"]
        first = next(iter(roles))
        roles[first] += extra

    return add


@pytest.mark.parametrize(
    ("extra", "passes"),
    [
        pytest.param(LIVE_LATE_CAPTURE_STEPS, True, id="as-late-as-a-capture-may-be"),
        pytest.param(LIVE_LATE_CAPTURE_STEPS + 1, False, id="one-more-fails"),
    ],
)
def test_a_harness_allows_its_companions_the_decisions_of_a_late_capture(
    harness_folder: Path, extra: int, passes: bool
) -> None:
    # a companion may declare the capture a few steps after the world: that many decisions
    # more than the truth's steps + 1 are no defect at the top level, one more is
    result = json.loads((harness_folder / "result.json").read_text())
    decided = sum(result["uavs"]["3"]["roles"].values())
    _edit_result(_more_roles(extra + result["steps"] + 1 - decided))(harness_folder)
    report = check_run(harness_folder, plot=False)
    assert ("figures" not in _failed(report)) is passes, _lines(report)


@pytest.mark.parametrize(
    ("late", "passes"),
    [
        pytest.param(-LIVE_STEP_TOLERANCE, True, id="a-step-before"),
        pytest.param(-LIVE_STEP_TOLERANCE - 1, False, id="two-before-fail"),
        pytest.param(LIVE_LATE_CAPTURE_STEPS, True, id="three-after"),
        pytest.param(LIVE_LATE_CAPTURE_STEPS + 1, False, id="four-after-fail"),
    ],
)
def test_a_companion_may_record_the_capture_late_not_early(
    harness_folder: Path, late: int, passes: bool
) -> None:
    """Early would be a capture the world had not seen; late is a capture declared a margin
    inside the radius (sitl_mock/check_report.py)."""
    truth = json.loads((harness_folder / "result.json").read_text())["caught_step"]
    _edit_result(lambda d: d.update(caught_step=truth + late), "uav4")(harness_folder)
    report = check_run(harness_folder, plot=False)
    assert ("companions" not in _failed(report)) is passes, _lines(report)
    if not passes:
        (line,) = [c.line() for c in report.checks if c.name == "companions"]
        assert f"uav4: caught_step {truth + late} (" in line


def _empty_knowledge(data: dict[str, Any]) -> None:
    for uav in data["uavs"].values():
        uav.update(planner_ticks={}, roles={})
        uav.pop("vt_followed_ticks")


def _move_uav(data: dict[str, Any]) -> None:
    x, y = data["uavs"]["3"]["track"][4]
    data["uavs"]["3"]["track"][4] = [x + 0.5, y]


BROKEN_HARNESS: list[tuple[str, Edit, str]] = [
    ("top-level-knows-no-planners", _edit_result(_empty_knowledge), "companions"),
    (
        "companion-saw-another-outcome",
        _edit_result(
            lambda d: d.update(outcome="aborted", caught_step=None, caught_by=None), "uav3"
        ),
        "companions",
    ),
    (
        "companion-caught-far-from-the-truth",
        _edit_result(lambda d: d.update(caught_step=d["caught_step"] - 5), "uav4"),
        "companions",
    ),
    ("track-not-the-truth", _edit_result(_move_uav), "truth"),
    ("missing-truth", _delete("mock/truth.jsonl"), "files"),
    ("missing-companion-result", _delete("uav3/result.json"), "companions"),
    ("missing-top-world", _delete("world.npz"), "files"),
]


@pytest.mark.parametrize(
    ("edit", "check"),
    [(e, c) for _, e, c in BROKEN_HARNESS],
    ids=[name for name, _, _ in BROKEN_HARNESS],
)
def test_a_broken_harness_folder_fails_the_check_that_owns_the_defect(
    harness_folder: Path, edit: Edit, check: str
) -> None:
    edit(harness_folder)
    report = check_run(harness_folder, plot=False)
    assert check in _failed(report), _lines(report)


# -- companion --------------------------------------------------------------------------------


@pytest.fixture
def companion_folder(lockstep_source: Path, tmp_path: Path) -> Path:
    """A companion's folder: its own track and the target as it heard it."""
    out = tmp_path / "uav2"
    out.mkdir()
    result = RunResult.model_validate_json((lockstep_source / "result.json").read_text())
    own = result.model_copy(update={"mode": "live", "options": {"sysid": 2}})
    (out / "result.json").write_text(own.to_json())
    shutil.copy(lockstep_source / "world.npz", out / "world.npz")
    (out / "uav2.tlog").write_bytes(b"")
    (out / "mqtt-uav2.jsonl").write_text("")
    return out


def test_a_companion_folder_passes_with_its_own_view_checked_loosely(
    companion_folder: Path,
) -> None:
    report = check_run(companion_folder)
    assert report.passed, _lines(report)
    skipped = {c.name for c in report.checks if c.status == "SKIP"}
    assert skipped == {"no earlier capture", "separation"}  # it knows only its own truth


def _steps_points(data: dict[str, Any]) -> None:
    """Issue 16's companion: steps 12, caught_step 12, tracks of 12 points."""
    data["target_track"].pop()
    data["uavs"]["2"]["track"].pop()


BROKEN_COMPANION: list[tuple[str, Edit, str]] = [
    ("tracks-of-steps-points", _edit_result(_steps_points), "tracks"),
    ("no-world", _delete("world.npz"), "files"),
    ("no-tlog", _delete("uav2.tlog"), "files"),
]


@pytest.mark.parametrize(
    ("edit", "check"),
    [(e, c) for _, e, c in BROKEN_COMPANION],
    ids=[name for name, _, _ in BROKEN_COMPANION],
)
def test_a_broken_companion_folder_fails_the_check_that_owns_the_defect(
    companion_folder: Path, edit: Edit, check: str
) -> None:
    edit(companion_folder)
    assert check in _failed(check_run(companion_folder))


def test_a_capture_by_a_peer_is_not_judged_from_a_companion_folder(
    companion_folder: Path,
) -> None:
    _edit_result(lambda d: d.update(caught_by=3))(companion_folder)
    report = check_run(companion_folder)
    assert report.passed, _lines(report)
    assert any(c.name == "capture" and c.status == "SKIP" for c in report.checks)


# -- command ----------------------------------------------------------------------------------


def test_the_command_prints_one_line_per_check_and_exits_0_or_1(
    lockstep_folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["check", str(lockstep_folder)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines
    assert all(line.startswith("PASS ") for line in lines)
    (lockstep_folder / "world.npz").unlink()
    assert main(["check", str(lockstep_folder)]) == 1
    assert "FAIL files: missing world.npz" in capsys.readouterr().out


def test_the_command_exits_2_on_a_usage_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["check", str(tmp_path / "nowhere")]) == 2
    assert "is not a directory" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["check"])
    assert exc.value.code == 2
