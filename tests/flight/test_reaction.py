"""When the tracking loop decides again between steps, and how it waits for news."""

from __future__ import annotations

import asyncio

import pytest

from companion.core.observation import TargetObs
from companion.core.vtbt import VtAssignment
from companion.flight.reaction import DecisionInputs, Reaction, news_first

IN_CELL_3_4 = DecisionInputs.of(TargetObs(3.2, 4.9), None)


@pytest.mark.parametrize(
    ("target", "expected"),
    [
        pytest.param(TargetObs(3.2, 4.9), (3, 4), id="inside-a-cell"),
        pytest.param(TargetObs(3.0, 4.0), (3, 4), id="on-its-corner"),
        pytest.param(TargetObs(-0.5, 2.0), (-1, 2), id="off-the-map-floors"),
        pytest.param(None, None, id="no-sighting"),
    ],
)
def test_the_inputs_hold_the_targets_cell(
    target: TargetObs | None, expected: tuple[int, int] | None
) -> None:
    assert DecisionInputs.of(target, None).target_cell == expected


def test_an_assignment_compares_by_main_and_slots_not_by_its_step() -> None:
    a = VtAssignment(term=1, main=2, targets={3: (5, 6), 2: (4, 4)}, step=7)
    b = VtAssignment(term=1, main=2, targets={2: (4, 4), 3: (5, 6)}, step=8)
    moved = VtAssignment(term=1, main=2, targets={2: (4, 4), 3: (5, 7)}, step=8)
    assert DecisionInputs.of(None, a) == DecisionInputs.of(None, b)
    assert DecisionInputs.of(None, a) != DecisionInputs.of(None, moved)


def test_nothing_is_redecided_before_the_steps_own_decision() -> None:
    reaction = Reaction()
    assert not reaction.worth_redeciding(0, IN_CELL_3_4)
    reaction.decided(0, IN_CELL_3_4)
    assert not reaction.worth_redeciding(1, DecisionInputs.of(TargetObs(9.0, 9.0), None))


def test_only_a_change_of_cell_or_assignment_is_worth_a_decision() -> None:
    reaction = Reaction()
    reaction.decided(5, IN_CELL_3_4)
    assert not reaction.worth_redeciding(5, DecisionInputs.of(TargetObs(3.9, 4.1), None))
    assert reaction.worth_redeciding(5, DecisionInputs.of(TargetObs(4.1, 4.1), None))
    assert reaction.worth_redeciding(5, DecisionInputs.of(None, None))


def test_redecisions_are_capped_per_step_and_the_cap_resets_at_the_next_step() -> None:
    reaction = Reaction(max_per_step=2)
    reaction.decided(5, IN_CELL_3_4)
    for x in (4.5, 5.5):
        inputs = DecisionInputs.of(TargetObs(x, 4.5), None)
        assert reaction.worth_redeciding(5, inputs)
        reaction.redecided(5, inputs)
    assert not reaction.worth_redeciding(5, DecisionInputs.of(TargetObs(6.5, 4.5), None))
    reaction.decided(6, DecisionInputs.of(TargetObs(6.5, 4.5), None))
    assert reaction.worth_redeciding(6, DecisionInputs.of(TargetObs(7.5, 4.5), None))
    assert reaction.redecisions == 2


def test_a_negative_cap_is_refused() -> None:
    with pytest.raises(ValueError, match="max_per_step"):
        Reaction(max_per_step=-1)


async def _never() -> None:
    await asyncio.Event().wait()


async def _after(delay_s: float) -> None:
    await asyncio.sleep(delay_s)


async def _fails() -> None:
    raise RuntimeError("link gone")


@pytest.mark.asyncio
async def test_news_first_tells_which_came_first_and_leaves_no_task_behind() -> None:
    news = asyncio.Event()
    loop = asyncio.get_running_loop()
    loop.call_later(0.01, news.set)
    assert await news_first(_never(), news)
    assert not await news_first(_after(0.0), asyncio.Event())
    assert asyncio.all_tasks() == {asyncio.current_task()}


@pytest.mark.asyncio
async def test_an_error_of_the_wait_comes_out_as_it_is() -> None:
    with pytest.raises(RuntimeError, match="link gone"):
        await news_first(_fails(), asyncio.Event())
    assert asyncio.all_tasks() == {asyncio.current_task()}


@pytest.mark.asyncio
async def test_a_cancelled_wait_cancels_both_sides() -> None:
    waiter = asyncio.ensure_future(news_first(_never(), asyncio.Event()))
    await asyncio.sleep(0)
    waiter.cancel()
    with pytest.raises(asyncio.CancelledError):
        await waiter
    assert asyncio.all_tasks() == {asyncio.current_task()}
