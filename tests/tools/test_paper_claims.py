"""The reproduction's claims on constructed rows: pairing, scoring and the verdicts
(tools/paper_pairs.py, tools/paper_claims.py, tools/paper_sweep.py's configurations)."""

from __future__ import annotations

import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

import pytest

# The tools import their sibling modules by name, as when run as scripts.
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))

from paper_claims import claims, clear_verdict
from paper_pairs import head_to_head, pairs, score
from paper_stats import Interval, PairedTest
from paper_sweep import Config, _flight, sweep_configs


def _row(config: Config, caught_step: int | None, final: float = 0.0) -> dict[str, Any]:
    steps = caught_step if caught_step is not None else 400
    return {
        **asdict(config),
        "outcome": "caught" if caught_step is not None else "escaped",
        "caught_step": caught_step,
        "steps": steps,
        "final_distance_cells": 0.0 if caught_step is not None else final,
        "bound_steps": 10.0,
        "efficiency": None if caught_step is None else caught_step / 10.0,
        "collisions": 0,
        "path_length_cells": float(steps),
        "capture_area": "open" if caught_step is not None else None,
        "cumulative_path": [float(i) for i in range(steps + 1)],
    }


def _fig4(bt_steps: list[int | None], opp_steps: list[int | None]) -> list[dict[str, Any]]:
    rows = []
    for seed, (bt, opp) in enumerate(zip(bt_steps, opp_steps, strict=True), start=1):
        rows.append(_row(Config("fig4", "bt-opp", 1.0, 12, 1, seed, False), bt, 3.0))
        rows.append(_row(Config("fig4", "opp", 1.0, 12, 1, seed, False), opp, 3.0))
    return rows


def _verdicts(rows: list[dict[str, Any]]) -> dict[str, str]:
    return {c.claim: c.verdict for c in claims(rows)}


def test_score_ranks_captures_first_then_sooner_then_nearer() -> None:
    c = Config("fig5", "bt-opp", 1.0, 12, 1, 1, False)
    ranked = sorted([_row(c, None, 5.0), _row(c, 90), _row(c, None, 1.0), _row(c, 40)], key=score)
    assert [(r["caught_step"], r["final_distance_cells"]) for r in ranked] == [
        (40, 0.0),
        (90, 0.0),
        (None, 1.0),
        (None, 5.0),
    ]


def test_pairs_match_on_every_field_but_the_compared_one() -> None:
    a = [_row(Config("fig5", "bt-opp", 1.0, 12, 1, s, False), 50) for s in (1, 2, 3)]
    b = [_row(Config("fig5", "opp", 1.0, 12, 1, s, False), 60) for s in (2, 3, 4)]
    b.append(_row(Config("fig5", "opp", 1.5, 12, 1, 1, False), 10))  # another a: no pair
    matched = pairs(a, b, ("method",))
    assert [(x["seed"], y["seed"]) for x, y in matched] == [(2, 2), (3, 3)]
    test = head_to_head(matched)
    assert (test.a_better, test.b_better, test.ties) == (2, 0, 0)


@pytest.mark.parametrize(
    ("bt", "opp", "expected"),
    [
        ([50 + s for s in range(12)], [None] * 12, "agrees"),
        ([None] * 12, [50 + s for s in range(12)], "disagrees"),
        ([50] * 12, [50] * 12, "no difference"),
        ([None] * 6 + [70] * 6, [70] * 6 + [None] * 6, "no difference"),
    ],
    ids=["bt-opp-catches", "opp-catches", "identical", "split"],
)
def test_fig4_catch_claim_follows_the_paired_test(
    bt: list[int | None], opp: list[int | None], expected: str
) -> None:
    verdicts = _verdicts(_fig4(bt, opp))
    assert verdicts["Fig. 4: at equal speed BT-OPP catches the target, OPP does not"] == expected


def test_fig4_one_favourable_map_is_not_agreement() -> None:
    # The earlier doc's "agrees" rested on one map where BT-OPP caught and OPP did not.
    bt: list[int | None] = [116] + [80] * 9
    opp: list[int | None] = [None] + [80] * 9
    verdicts = _verdicts(_fig4(bt, opp))
    assert verdicts["Fig. 4: at equal speed BT-OPP catches the target, OPP does not"] == (
        "no difference"
    )


def test_fig4_equal_flown_length_is_no_shorter_path() -> None:
    verdicts = _verdicts(_fig4([100] * 10, [140] * 10))
    # Both fly one cell per step: to the last common step their paths are equally long, so
    # "clearly shorter" is refuted even though BT-OPP's whole run is shorter.
    assert verdicts["Fig. 4: BT-OPP's path is clearly shorter"] == "disagrees"
    assert verdicts["Fig. 4: BT-OPP catches sooner"] == "agrees"


def test_always_claim_is_refuted_by_one_escape() -> None:
    rows = [
        _row(
            Config("fig5", m, a, 12, 1, s, False, route="direct"),
            30 if (s, a) != (3, 1.5) else None,
            1.0,
        )
        for m in ("bt-opp", "opp")
        for a in (1.5, 2.0)
        for s in range(1, 6)
    ]
    verdicts = {(c.claim, c.setting): c.verdict for c in claims(rows)}
    key = (
        "Fig. 5: with a ≥ 1.5 BT-OPP always catches the target",
        "direct route, a ≥ 1.5, all d, maps",
    )
    assert verdicts[key] == "disagrees"


def test_configurations_that_fly_the_same_mission_share_a_run() -> None:
    configs = sweep_configs(quick=False)
    flights = {_flight(c) for c in configs}
    fig7_solo = [c for c in configs if c.experiment == "fig7" and c.trackers == 1]
    fig5 = {_flight(c) for c in configs if c.experiment == "fig5"}
    assert fig7_solo
    assert all(_flight(c) in fig5 for c in fig7_solo)
    assert len(flights) < len(configs)


def test_every_comparison_of_methods_uses_the_same_follower() -> None:
    configs = sweep_configs(quick=False)
    for experiment in ("fig4", "fig5", "fig7", "fig7_independent", "beyond", "budget"):
        assert {c.following for c in configs if c.experiment == experiment} == {"any_angle"}


@pytest.mark.parametrize(
    ("test", "ratio", "expected"),
    [
        (PairedTest("wilcoxon", 25, 5, 0, 1e-5), Interval(0.85, 0.8, 0.9), "agrees"),
        (PairedTest("wilcoxon", 25, 5, 0, 1e-5), Interval(0.998, 0.997, 0.999), "disagrees"),
        (PairedTest("wilcoxon", 6, 4, 0, 0.6), Interval(0.9, 0.7, 1.1), "no difference"),
        (PairedTest("wilcoxon", 2, 28, 0, 1e-6), Interval(1.2, 1.1, 1.3), "disagrees"),
        (PairedTest("wilcoxon", 25, 5, 0, 1e-5), Interval(0.93, 0.9, 0.96), "no difference"),
    ],
    ids=["clearly-shorter", "significant-but-tiny", "unclear", "longer", "interval-spans-5-%"],
)
def test_a_clear_difference_needs_a_five_percent_effect(
    test: PairedTest, ratio: Interval, expected: str
) -> None:
    assert clear_verdict(test, ratio) == expected
