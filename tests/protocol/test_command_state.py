"""The COMMAND_LONG/ACK state machine, driven event by event with explicit times."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.protocol.command_state import CommandDone, CommandPhase, CommandTracker, SendCommand

P7 = (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def _start(t: CommandTracker, now: float = 0.0, retries: int = 2) -> SendCommand:
    return t.start(400, P7, 2, 1, now_s=now, timeout_s=0.5, retries=retries)


def test_accepted_on_first_ack() -> None:
    t = CommandTracker()
    send = _start(t)
    assert (send.confirmation, send.key) == (0, (400, 2, 1))
    done = t.on_ack(400, mavlink.MAV_RESULT_ACCEPTED, 2, 1, now_s=0.1)
    assert done == CommandDone(400, (400, 2, 1), CommandPhase.ACCEPTED, 0, 1, 0.1)
    assert len(t) == 0
    assert t.on_ack(400, 0, 2, 1, 0.2) is None  # a late duplicate matches nothing


def test_retries_increment_confirmation_then_time_out() -> None:
    t = CommandTracker()
    _start(t, retries=2)
    assert t.poll(0.49) == []
    (resend1,) = t.poll(0.5)
    assert isinstance(resend1, SendCommand)
    assert resend1.confirmation == 1
    (resend2,) = t.poll(1.0)
    assert isinstance(resend2, SendCommand)
    assert resend2.confirmation == 2
    assert t.next_deadline_s() == 1.5
    (done,) = t.poll(1.5)
    assert isinstance(done, CommandDone)
    assert (done.phase, done.result, done.attempts, done.waited_s) == (
        CommandPhase.TIMED_OUT,
        None,
        3,
        1.5,
    )
    assert len(t) == 0


def test_ack_after_a_retry_counts_attempts() -> None:
    t = CommandTracker()
    _start(t)
    t.poll(0.5)
    done = t.on_ack(400, mavlink.MAV_RESULT_DENIED, 2, 1, 0.6)
    assert done is not None
    assert (done.phase, done.result, done.attempts) == (CommandPhase.REJECTED, 2, 2)


def test_in_progress_stops_resends_and_extends_deadline() -> None:
    t = CommandTracker()
    _start(t, retries=2)  # budget 3 * 0.5 = 1.5 s after IN_PROGRESS
    assert t.on_ack(400, mavlink.MAV_RESULT_IN_PROGRESS, 2, 1, 0.2) is None
    assert t.phase((400, 2, 1)) is CommandPhase.IN_PROGRESS
    assert t.poll(1.0) == []  # no resend while in progress
    done = t.on_ack(400, mavlink.MAV_RESULT_ACCEPTED, 2, 1, 1.2)
    assert done is not None
    assert done.phase is CommandPhase.ACCEPTED


def test_in_progress_then_silence_times_out() -> None:
    t = CommandTracker()
    _start(t, retries=0)
    t.on_ack(400, mavlink.MAV_RESULT_IN_PROGRESS, 2, 1, 0.1)
    assert t.poll(0.5) == []
    (done,) = t.poll(0.61)
    assert isinstance(done, CommandDone)
    assert done.phase is CommandPhase.TIMED_OUT


@pytest.mark.parametrize(
    ("command", "source"),
    [
        pytest.param(176, (2, 1), id="other-command"),
        pytest.param(400, (3, 1), id="other-system"),
        pytest.param(400, (2, 154), id="other-component"),
    ],
)
def test_acks_that_do_not_match_are_ignored(command: int, source: tuple[int, int]) -> None:
    t = CommandTracker()
    _start(t)
    assert t.on_ack(command, 0, *source, 0.1) is None
    assert t.phase((400, 2, 1)) is CommandPhase.WAITING


def test_concurrent_commands_are_independent() -> None:
    t = CommandTracker()
    _start(t)
    t.start(176, P7, 2, 1, now_s=0.2, timeout_s=0.5, retries=0)
    out = t.poll(0.7)
    kinds = [(type(a).__name__, a.key) for a in out]
    assert kinds == [("CommandDone", (176, 2, 1)), ("SendCommand", (400, 2, 1))]


@pytest.mark.parametrize(
    ("timeout_s", "retries", "params"),
    [
        pytest.param(0.0, 1, P7, id="zero-timeout"),
        pytest.param(math.nan, 1, P7, id="nan-timeout"),
        pytest.param(-1.0, 1, P7, id="negative-timeout"),
        pytest.param(0.5, -1, P7, id="negative-retries"),
        pytest.param(0.5, 1, (1.0,), id="short-params"),
    ],
)
def test_bad_arguments(timeout_s: float, retries: int, params: tuple[float, ...]) -> None:
    with pytest.raises(ValueError, match=r"timeout_s|retries|params"):
        CommandTracker().start(400, params, 2, 1, 0.0, timeout_s, retries)


def test_one_of_each_command_in_flight() -> None:
    t = CommandTracker()
    _start(t)
    with pytest.raises(ValueError, match="in flight"):
        _start(t)
    t.cancel((400, 2, 1))
    _start(t)
