"""The receiver's keep/drop decision for peer payloads, and the transit age of what it keeps.

``PeerFilter`` drops our own messages, payloads whose ``type`` or ``sysid`` does not match the
topic (every tracker writes only its own ``uav/<sysid>/`` subtree) or that speak for another
tracker, replays (``seq`` not newer than the last accepted from the same sender, epoch and kind;
an older epoch is a previous boot) and stamps or epochs no clock skew explains. It also measures
each message's transit age without trusting the sender's clock; whether that age makes the data
too old to use is decided once, by the core's ``PeerTable`` (see ``companion/core/peers.py``).
Signatures are checked before, by ``companion.protocol.peer_auth``. Sans I/O: every call takes
"now".
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass, field

from companion.protocol.peer_wire import PeerMessage, TargetMsg, VtAssignmentMsg, kind_of
from companion.protocol.topics import TopicKind, TopicRef

#: Messages per sender over which the smallest receive lag is taken (see ``PeerFilter``).
LAG_WINDOW = 32
#: A message whose lag is this much smaller than its sender's smallest recent one (wall
#: seconds) claims a stamp from the future: faster-than-ever transit explains milliseconds.
STAMP_AHEAD_S = 1.0
#: A new epoch (boot time, in the sender's clock) may be this far past the sender's clock now,
#: as estimated from its recent lags; a reboot cannot be later than now.
EPOCH_SLACK_S = 60.0
#: Bound on the first epoch and stamp heard from a sender, against our own clock: clocks of
#: drones without NTP may be off by minutes or be decades behind, never a day ahead.
MAX_CLOCK_AHEAD_S = 86_400.0
_AHEAD = frozenset({"implausible_stamp", "implausible_epoch"})


@dataclass(slots=True)
class SenderState:
    """What the filter keeps per fleet member: a fixed size, whatever the sender sends.

    Attributes:
        epoch: the sender's current boot id.
        last_seq: the last accepted sequence number per kind, in ``epoch``.
        lags: receive lags of its last ``LAG_WINDOW`` accepted messages (any epoch: a reboot
            keeps the clock).
        refused_ahead: messages refused in a row for claiming a future stamp or epoch.
    """

    epoch: int
    last_seq: dict[TopicKind, int] = field(default_factory=dict)
    lags: deque[float] = field(default_factory=lambda: deque(maxlen=LAG_WINDOW))
    refused_ahead: int = 0


@dataclass
class PeerFilter:
    """The receiver's keep/drop decision, and the transit age of what it keeps.

    Authorship: the payload's ``type`` and ``sysid`` must be the topic's (``topic_mismatch``,
    ``topic_sysid_mismatch``), and what a tracker says is about itself (an assignment's
    ``main_sysid``, a sighting's ``source_sysid``: ``author_mismatch``). Our own echoes are
    ``own``; with a ``fleet``, other senders are ``unknown_sender`` and never tracked.

    Replay protection, as MAVLink signing does it, per sender: the epoch never goes back
    (``old_epoch``), and within an epoch each kind's ``seq`` strictly increases
    (``duplicate``; per kind because the broker reorders QoS 0 and QoS 1 traffic).

    Ages are measured without trusting the sender's clock to agree with ours. Each message's
    lag (receive time minus its stamp ``t``) is the transit time plus the clock offset; the
    smallest lag over the sender's last ``LAG_WINDOW`` messages estimates that offset (plus the
    fastest transit), so ``lag - smallest`` is how much later than the best case a message
    came. Drones without NTP, seconds apart, keep their fresh messages; a message that sat in
    a queue still shows its delay. A clock stepped back is forgotten after a window.

    Plausibility, judged the same skew-proof way: a stamp more than ``STAMP_AHEAD_S`` ahead of
    the sender's recent ones, or a new epoch later than the sender's clock now (its recent lags
    tell) plus ``EPOCH_SLACK_S``, is dropped (``implausible_stamp``, ``implausible_epoch``) and
    never becomes the baseline, so one forged message cannot make a peer's genuine traffic
    look old or outdated. The first message from a sender can only be bounded against our own
    clock (``MAX_CLOCK_AHEAD_S``). When messages are ``authenticated``, the refused ones were
    signed by the sender itself, so ``LAG_WINDOW`` of them in a row mean its clock really
    stepped forward: they become the new baseline. Unsigned, a flood of forgeries could walk
    the baseline that way, so it never is.

    Retained deliveries are the broker replaying an old message: judged, never adopted.

    State is one ``SenderState`` per sender: at most the fleet's size (254 without a fleet).

    Args:
        own_sysid: our sysid (our own messages come back from the broker and are dropped).
        fleet: the sysids whose messages are tracked; None for any.
        authenticated: whether every message checked was signed by its sender.

    Attributes:
        drops: dropped messages by reason.
        last_age_s: the age ``check`` measured for the message it judged last.
    """

    own_sysid: int
    fleet: frozenset[int] | None = None
    authenticated: bool = False
    drops: Counter[str] = field(default_factory=Counter)
    senders: dict[int, SenderState] = field(default_factory=dict)
    last_age_s: float = 0.0

    def check(
        self,
        ref: TopicRef,
        message: PeerMessage,
        now_s: float,
        retained: bool = False,
        wall_s: float | None = None,
    ) -> str | None:
        """Why to drop ``message`` received on ``ref`` at ``now_s``, or None to keep it.

        ``now_s`` is on a clock that is never stepped (monotonic): lags are taken against it,
        and the window's minimum absorbs any fixed offset from the sender's clock. ``wall_s``
        (default ``now_s``) is our wall clock, only for bounding a sender's first message.
        Keeping a (non-retained) message records its epoch, seq and lag, so call this once
        per delivery.
        """
        kind = kind_of(message)
        if kind is not ref.kind:
            return "topic_mismatch"
        if message.sysid != ref.sysid:
            return "topic_sysid_mismatch"
        if not _speaks_for_itself(message):
            return "author_mismatch"
        if message.sysid == self.own_sysid:
            return "own"
        if self.fleet is not None and message.sysid not in self.fleet:
            return "unknown_sender"
        wall = now_s if wall_s is None else wall_s
        lag = now_s - message.t
        state = self.senders.get(message.sysid)
        if state is None:
            reason = self._first_implausible(message, wall)
            if reason is not None or retained:
                self.last_age_s = 0.0
                return reason
            state = self.senders[message.sysid] = SenderState(message.epoch)
        else:
            reason = self._judge(state, kind, message, lag, now_s, wall)
            if retained:
                self.last_age_s = max(0.0, lag - min(state.lags, default=lag))
                return reason
            if reason in _AHEAD:
                state.refused_ahead += 1
                if not (self.authenticated and state.refused_ahead >= LAG_WINDOW):
                    return reason
                state.lags.clear()  # the sender's own clock stepped: start over from here
            elif reason is not None:
                return reason
            if message.epoch != state.epoch:
                state.epoch = message.epoch
                state.last_seq.clear()
        state.refused_ahead = 0
        state.last_seq[kind] = message.seq
        state.lags.append(lag)
        self.last_age_s = lag - min(state.lags)
        return None

    def _first_implausible(self, message: PeerMessage, now_s: float) -> str | None:
        limit_s = now_s + MAX_CLOCK_AHEAD_S
        if message.epoch > limit_s * 1000:
            return "implausible_epoch"
        if message.t > limit_s:
            return "implausible_stamp"
        return None

    def _judge(
        self,
        state: SenderState,
        kind: TopicKind,
        message: PeerMessage,
        lag: float,
        now_s: float,
        wall_s: float,
    ) -> str | None:
        if message.epoch < state.epoch:
            return "old_epoch"
        if message.epoch == state.epoch:
            last = state.last_seq.get(kind)
            if last is not None and message.seq <= last:
                return "duplicate"
        smallest = min(state.lags, default=lag)
        if lag < smallest - STAMP_AHEAD_S:
            return "implausible_stamp"
        if message.epoch > state.epoch:
            sender_now_s = now_s - smallest  # the sender's clock now, as its lags tell
            if (
                message.epoch
                > (min(sender_now_s, wall_s + MAX_CLOCK_AHEAD_S) + EPOCH_SLACK_S) * 1000
            ):
                return "implausible_epoch"
        return None

    def count(self, reason: str) -> None:
        """Count a drop decided elsewhere (foreign topic, invalid payload, signature)."""
        self.drops[reason] += 1


def _speaks_for_itself(message: PeerMessage) -> bool:
    if isinstance(message, VtAssignmentMsg):
        return message.main_sysid == message.sysid
    if isinstance(message, TargetMsg):
        return message.source_sysid == message.sysid
    return True
