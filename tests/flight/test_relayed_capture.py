"""A capture heard from its catcher is recorded at the catcher's step, within reason."""

from __future__ import annotations

import pytest

from companion.core.mission_loader import load_mission, shipped_missions_dir
from companion.core.outcome import Outcome
from companion.core.recorder import RunRecorder
from companion.flight.fleet_steps import MAX_RELAY_STEPS, relayed_capture_step


@pytest.mark.parametrize(
    ("outcome", "said", "own", "recorded"),
    [
        pytest.param("caught", 40, 42, 40, id="heard-two-steps-late"),
        pytest.param("caught", 42, 42, 42, id="heard-at-once"),
        pytest.param("caught", 42 - MAX_RELAY_STEPS, 42, 42 - MAX_RELAY_STEPS, id="at-the-limit"),
        pytest.param("caught", 42 - MAX_RELAY_STEPS - 1, 42, None, id="too-early-to-believe"),
        pytest.param("caught", 43, 42, None, id="a-step-we-have-not-reached"),
        pytest.param("caught", None, 42, None, id="no-step-said"),
        pytest.param("escaped", 40, 42, None, id="not-a-capture"),
    ],
)
def test_the_recorded_step_of_a_relayed_capture(
    outcome: str, said: int | None, own: int, recorded: int | None
) -> None:
    assert relayed_capture_step(outcome, said, own) == recorded


def test_a_recorder_holds_a_capture_before_its_last_step() -> None:
    mission = load_mission(shipped_missions_dir() / "open_field.toml")
    recorder = RunRecorder(mission, [2], mode="live")
    for k in range(4):
        recorder.record_step(k, (5.0, 5.0), {2: (1.0 + k, 1.0)})
    with pytest.raises(ValueError, match="caught_step 4"):
        recorder.finish(Outcome.CAUGHT, caught_by=3, caught_step=4)
    recorder.finish(Outcome.CAUGHT, caught_by=3, caught_step=1)
    assert (recorder.caught_step, recorder.steps) == (1, 3)


def test_only_a_capture_has_a_caught_step() -> None:
    mission = load_mission(shipped_missions_dir() / "open_field.toml")
    recorder = RunRecorder(mission, [2], mode="live")
    recorder.record_step(0, (5.0, 5.0), {2: (1.0, 1.0)})
    with pytest.raises(ValueError, match="escaped"):
        recorder.finish(Outcome.ESCAPED, caught_step=0)
