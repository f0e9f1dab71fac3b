"""KindQueues and SenderRate: the inbound path's flood control."""

from __future__ import annotations

import asyncio

import pytest

from companion.adapters.kind_queues import KindQueues, SenderRate


def test_items_come_out_in_arrival_order_across_kinds() -> None:
    q: KindQueues[str, int] = KindQueues({"a": 4, "b": 4})
    for kind, item in [("a", 1), ("b", 2), ("a", 3), ("b", 4)]:
        assert q.send(kind, item)
    assert [q.get_nowait() for _ in range(4)] == [1, 2, 3, 4]
    with pytest.raises(IndexError):
        q.get_nowait()


def test_a_flooded_kind_drops_its_own_oldest_and_leaves_the_others_alone() -> None:
    q: KindQueues[str, str] = KindQueues({"flood": 3, "state": 3})
    q.send("state", "s1")
    sent = [q.send("flood", f"f{k}") for k in range(10_000)]
    q.send("state", "s2")
    assert sent.count(False) == 10_000 - 3
    assert q.overflowed == {"flood": 10_000 - 3}
    assert q.sizes() == {"flood": 3, "state": 2}
    # the state sent after the flood waits only for the flooded kind's capacity
    assert [q.get_nowait() for _ in range(len(q))] == ["s1", "f9997", "f9998", "f9999", "s2"]


def test_capacities_must_be_positive() -> None:
    with pytest.raises(ValueError, match="> 0"):
        KindQueues({"a": 0})
    with pytest.raises(ValueError, match="> 0"):
        KindQueues({})


@pytest.mark.asyncio
async def test_the_reader_waits_for_items_and_ends_once_closed_and_drained() -> None:
    q: KindQueues[str, int] = KindQueues({"a": 2})
    reader = asyncio.create_task(q.receive())
    await asyncio.sleep(0)
    assert not reader.done()
    q.send("a", 7)
    assert await asyncio.wait_for(reader, 1) == 7
    q.send("a", 8)
    q.close()
    assert not q.send("a", 9)
    assert [item async for item in q] == [8]
    q.reopen()
    assert q.send("a", 10)


def test_each_sender_gets_its_own_budget_refilled_over_time() -> None:
    rate = SenderRate(rate_hz=10.0)
    assert [rate.allow(4, 0.0) for _ in range(12)].count(True) == 10
    assert rate.allow(5, 0.0)  # another sender is not affected
    assert not rate.allow(4, 0.05)
    assert rate.allow(4, 0.1)  # a tenth of a second buys one check
    assert [rate.allow(4, 100.0) for _ in range(12)].count(True) == 10  # never above the burst
    assert len(rate) == 2
    with pytest.raises(ValueError, match="> 0"):
        SenderRate(0.0)
