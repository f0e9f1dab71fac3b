"""Whether a sender's envelope (epoch, seq, stamp) can be explained by what we saw of it.

Every peer message carries its sender's boot epoch (boot time in ms on the sender's clock),
a sequence number counting every message it sent, and its send time ``t`` (seconds, same
clock). A receiver that adopted whatever arrived as the new baseline could be blinded by one
message: an epoch of 2**62 or a stamp far in the future makes every genuine message after it
look old. ``StampJudge`` adopts only what it can explain:

``not_member``
    the sender is not a tracker of the mission; nothing is stored for it.
``clock_offset``
    the stamp is more than ``max_clock_offset_s`` from our clock (drones without NTP differ by
    seconds, not by this).
``epoch_after_stamp``
    the sender says it booted after it sent the message.
``old_epoch``
    a previous boot of the sender.
``epoch_ahead``
    a reboot later than the time since we last heard the sender allows.
``stamp_ahead`` / ``seq_ahead``
    the stamp advanced more than our clock did since the baseline (plus ``tolerance_s``), or
    the sequence number more than ``max_rate_per_s`` messages per second of it (plus
    ``SEQ_SLACK``). Sequence numbers are per sender across topics, which may reorder, so a
    smaller one is no error here (duplicates are the bus filter's, per topic).

A rejected message is never the new baseline. So that a sender whose clock really stepped (an
NTP sync after boot) is not shut out for good, ``REBASELINE_AFTER`` rejected messages in a row
that agree with each other (each explainable from the one before) become the baseline; the
absolute checks (``clock_offset``, ``epoch_after_stamp``) are never waived. Memory per sender
is two fixed records (the baseline and that candidate), and only for fleet members.

Times: ``stamp_s`` is the sender's clock and ``now_s`` ours, in the same unit (wall seconds on
a live bus).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass

from companion.core.plausibility.limits import Verdict

__all__ = ["REBASELINE_AFTER", "SEQ_SLACK", "SenderBaseline", "StampJudge"]

#: Rejected, mutually consistent messages in a row that become a sender's new baseline.
REBASELINE_AFTER = 16
#: Sequence numbers a sender may skip beyond its rate (messages it sent that we never got).
SEQ_SLACK = 256


@dataclass(frozen=True, slots=True)
class SenderBaseline:
    """What we last accepted from a sender: its envelope and when we received it."""

    epoch: int
    seq: int
    stamp_s: float
    received_s: float


@dataclass(frozen=True, slots=True)
class _Candidate:
    baseline: SenderBaseline
    count: int


class StampJudge:
    """The envelope plausibility check of one receiver.

    Args:
        members: the fleet's sysids (only these are tracked).
        max_clock_offset_s: the largest believable gap between a sender's clock and ours.
        tolerance_s: how much a stamp may run ahead of our clock's progress (transit jitter).
        max_rate_per_s: the most messages a sender sends per second of our clock.

    Attributes:
        drops: rejected envelopes by reason (see the module docstring).
    """

    def __init__(
        self,
        members: Iterable[int],
        *,
        max_clock_offset_s: float = 600.0,
        tolerance_s: float = 5.0,
        max_rate_per_s: float = 200.0,
    ) -> None:
        self._members = frozenset(members)
        self._max_clock_offset_s = max_clock_offset_s
        self._tolerance_s = tolerance_s
        self._max_rate_per_s = max_rate_per_s
        self._baselines: dict[int, SenderBaseline] = {}
        self._candidates: dict[int, _Candidate] = {}
        self.drops: Counter[str] = Counter()

    def baseline(self, sender: int) -> SenderBaseline | None:
        """The sender's current baseline, None before its first accepted message."""
        return self._baselines.get(sender)

    def judge(self, sender: int, epoch: int, seq: int, stamp_s: float, now_s: float) -> Verdict:
        """Judge one envelope received at ``now_s``; an accepted one moves the baseline."""
        if sender not in self._members:
            return self._drop("not_member")
        if abs(stamp_s - now_s) > self._max_clock_offset_s:
            return self._drop("clock_offset")
        if epoch / 1000.0 > stamp_s + self._tolerance_s:
            return self._drop("epoch_after_stamp")
        here = SenderBaseline(epoch, seq, stamp_s, now_s)
        base = self._baselines.get(sender)
        if base is None:
            self._baselines[sender] = here
            return Verdict.accept("first")
        reason = self._unexplained(base, here)
        if reason is None:
            self._baselines[sender] = self._advance(base, here)
            self._candidates.pop(sender, None)
            return Verdict.accept()
        if reason == "old_epoch":
            return self._drop(reason)
        candidate = self._candidates.get(sender)
        if candidate is not None and self._unexplained(candidate.baseline, here) is None:
            candidate = _Candidate(self._advance(candidate.baseline, here), candidate.count + 1)
        else:
            candidate = _Candidate(here, 1)
        if candidate.count >= REBASELINE_AFTER:
            self._baselines[sender] = candidate.baseline
            self._candidates.pop(sender, None)
            return Verdict.accept("rebaselined")
        self._candidates[sender] = candidate
        return self._drop(reason)

    def _unexplained(self, base: SenderBaseline, here: SenderBaseline) -> str | None:
        elapsed_s = max(0.0, here.received_s - base.received_s)
        if here.epoch < base.epoch:
            return "old_epoch"
        if here.epoch > base.epoch:
            if here.epoch / 1000.0 - base.stamp_s > elapsed_s + self._tolerance_s:
                return "epoch_ahead"
            return None
        if here.stamp_s - base.stamp_s > elapsed_s + self._tolerance_s:
            return "stamp_ahead"
        allowed_seq = self._max_rate_per_s * (elapsed_s + self._tolerance_s) + SEQ_SLACK
        if here.seq - base.seq > allowed_seq:
            return "seq_ahead"
        return None

    @staticmethod
    def _advance(base: SenderBaseline, here: SenderBaseline) -> SenderBaseline:
        if here.epoch > base.epoch:
            return here
        return SenderBaseline(
            base.epoch, max(base.seq, here.seq), max(base.stamp_s, here.stamp_s), here.received_s
        )

    def _drop(self, reason: str) -> Verdict:
        self.drops[reason] += 1
        return Verdict.reject(reason)
