"""Envelope plausibility: what cannot be explained is dropped and never becomes the baseline."""

from __future__ import annotations

import pytest

from companion.core.plausibility.stamps import REBASELINE_AFTER, SEQ_SLACK, StampJudge

BOOT_MS = 1_000_000  # the sender booted at t = 1000 s
NOW = 1_010.0


@pytest.fixture
def judge() -> StampJudge:
    judge = StampJudge({2, 3})
    assert judge.judge(3, BOOT_MS, 10, NOW, NOW).reason == "first"
    return judge


@pytest.mark.parametrize(
    ("sender", "epoch", "seq", "stamp_s", "now_s", "reason"),
    [
        pytest.param(3, BOOT_MS, 11, NOW + 1, NOW + 1, "plausible", id="next-message"),
        pytest.param(3, BOOT_MS, 5, NOW + 1, NOW + 1, "plausible", id="reordered-across-topics"),
        pytest.param(3, BOOT_MS, 11, NOW - 3, NOW + 1, "plausible", id="late-delivery"),
        pytest.param(3, BOOT_MS + 20_000, 0, NOW + 20, NOW + 20, "plausible", id="a-reboot"),
        pytest.param(99, BOOT_MS, 11, NOW, NOW, "not_member", id="not-a-tracker"),
        pytest.param(3, 2**62, 11, NOW, NOW, "epoch_after_stamp", id="epoch-2-62"),
        pytest.param(3, BOOT_MS, 11, 1e15, NOW, "clock_offset", id="far-future-stamp"),
        pytest.param(3, BOOT_MS, 11, NOW + 60, NOW + 1, "stamp_ahead", id="stamp-runs-ahead"),
        pytest.param(3, BOOT_MS, 2**40, NOW + 1, NOW + 1, "seq_ahead", id="seq-jump"),
        pytest.param(3, BOOT_MS - 1, 11, NOW + 1, NOW + 1, "old_epoch", id="previous-boot"),
        pytest.param(3, BOOT_MS + 300_000, 0, NOW + 300, NOW + 1, "epoch_ahead",
                     id="reboot-in-the-future"),
    ],
)  # fmt: skip
def test_an_envelope_is_judged_against_the_senders_baseline(
    judge: StampJudge,
    sender: int,
    epoch: int,
    seq: int,
    stamp_s: float,
    now_s: float,
    reason: str,
) -> None:
    before = judge.baseline(3)
    verdict = judge.judge(sender, epoch, seq, stamp_s, now_s)
    assert (verdict.accepted, verdict.reason) == (reason == "plausible", reason)
    if not verdict.accepted:
        assert judge.baseline(3) == before
        assert judge.drops == {reason: 1}
    assert judge.baseline(99) is None


def test_one_implausible_message_does_not_hide_the_senders_genuine_ones(
    judge: StampJudge,
) -> None:
    assert not judge.judge(3, BOOT_MS, 2**40, NOW + 1e2, NOW + 1).accepted
    for k in range(2, 40):
        assert judge.judge(3, BOOT_MS, 10 + k, NOW + k, NOW + k).accepted


def test_a_clock_that_really_stepped_is_adopted_after_a_run_of_agreeing_messages(
    judge: StampJudge,
) -> None:
    step_s = 120.0
    verdicts = [
        judge.judge(3, BOOT_MS, 11 + k, NOW + step_s + k * 0.1, NOW + k * 0.1)
        for k in range(REBASELINE_AFTER)
    ]
    assert [v.reason for v in verdicts[:-1]] == ["stamp_ahead"] * (REBASELINE_AFTER - 1)
    assert verdicts[-1].reason == "rebaselined"
    assert judge.judge(3, BOOT_MS, 100, NOW + step_s + 2, NOW + 2).accepted


def test_the_sequence_may_skip_what_was_lost(judge: StampJudge) -> None:
    assert judge.judge(3, BOOT_MS, 10 + SEQ_SLACK, NOW, NOW).accepted
