"""The paper's claims (and the earlier doc's) tested on the sweep's rows.

``claims(rows)`` returns one ``Claim`` per claim and stratum: the claim, our figure with its
95 % interval, the test and its result, and the verdict by the stated rule
(``paper_stats.verdict``, or ``ALWAYS_RULE``, ``NULL_RULE``, ``CLEAR_RULE`` here);
``claims_table`` and ``verdict_counts`` turn them into ``paper_markdown.Table``s. The other
tables are in ``paper_details``.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

from paper_markdown import Table, a_text, p_text, rate_text, tally
from paper_pairs import (
    Row,
    capture_steps,
    discordant_captures,
    head_to_head,
    mean_of,
    median_step,
    paired_values,
    pairs,
    select,
    step_text,
)
from paper_stats import ALPHA, Interval, PairedTest, Verdict, bootstrap, verdict

PAIRED_RULE = (
    f"paired test rejects at {ALPHA * 100:g} % in the claim's direction: agrees; the other way: "
    "disagrees; else no difference"
)
ALWAYS_RULE = "every run caught: agrees; any run not caught: disagrees"
#: A claim of a *clear* difference in a ratio needs more than this relative effect.
CLEAR_MARGIN = 0.05
CLEAR_RULE = (
    f"paired test rejects in the claim's direction and the ratio's interval lies below "
    f"{1 - CLEAR_MARGIN:g}: agrees; the interval lies above {1 - CLEAR_MARGIN:g} (less than "
    f"{CLEAR_MARGIN:.0%} shorter, whatever the test) or the test rejects the other way: "
    "disagrees; else no difference"
)
NULL_RULE = (
    f"paired test rejects at {ALPHA * 100:g} %: disagrees (it does change the outcome); "
    "else agrees (no difference shown)"
)


@dataclass(frozen=True)
class Claim:
    """One row of the claims table."""

    claim: str
    setting: str
    figure: str
    test: str
    rule: str
    verdict: str


def _path_at_common_step(a: Row, b: Row) -> tuple[float, float]:
    """The two flown lengths at the last step both runs reached."""
    step = min(len(a["cumulative_path"]), len(b["cumulative_path"])) - 1
    return float(a["cumulative_path"][step]), float(b["cumulative_path"][step])


def claims(rows: Sequence[Row]) -> list[Claim]:
    """Every claim of the table, in the paper's order."""
    out: list[Claim] = []
    out += _fig4(rows)
    out += _fig5(rows)
    out += _fig7(rows)
    out += _beyond(rows)
    return out


def _fig4(rows: Sequence[Row]) -> list[Claim]:
    fig4 = select(rows, experiment="fig4")
    bt, opp = select(fig4, method="bt-opp"), select(fig4, method="opp")
    if not bt or not opp:
        return []
    matched = pairs(bt, opp, ("method",))
    setting = f"shipped mission, a = 1, {len(matched)} maps"
    caught = discordant_captures(matched)
    out = [
        Claim(
            "Fig. 4: at equal speed BT-OPP catches the target, OPP does not",
            setting,
            f"catch rate BT-OPP {rate_text(bt)}, OPP {rate_text(opp)}",
            f"exact McNemar: caught by BT-OPP only {caught.a_better}, by OPP only "
            f"{caught.b_better}, both or neither {caught.ties}; p = {p_text(caught.p_value)}",
            PAIRED_RULE,
            verdict(caught),
        )
    ]
    both = paired_values(matched, capture_steps)
    overall = head_to_head(matched)
    out.append(
        Claim(
            "Fig. 4: BT-OPP catches sooner",
            setting,
            f"median capture step BT-OPP {step_text(median_step(bt))}, "
            f"OPP {step_text(median_step(opp))}; both caught: {both.pairs} maps, "
            f"Wilcoxon p = {p_text(both.p_value)}",
            "sign test, caught before uncaught, then sooner: " + tally(overall, "BT-OPP", "OPP"),
            PAIRED_RULE,
            verdict(overall),
        )
    )
    lengths = paired_values(matched, _path_at_common_step)
    ratios = [x / y for x, y in (_path_at_common_step(a, b) for a, b in matched) if y > 0]
    ratio = bootstrap(ratios)
    out.append(
        Claim(
            "Fig. 4: BT-OPP's path is clearly shorter",
            setting + ", flown length at the last step both runs reached",
            f"median length ratio BT-OPP / OPP {ratio.text(3)}",
            "Wilcoxon on the length difference: " + tally(lengths, "BT-OPP", "OPP"),
            CLEAR_RULE,
            clear_verdict(lengths, ratio),
        )
    )
    return out


def clear_verdict(test: PairedTest, ratio: Interval) -> Verdict:
    """``CLEAR_RULE``: A's value is clearly smaller than B's (``ratio`` = A / B)."""
    tested = verdict(test)
    if tested == "agrees" and ratio.high < 1 - CLEAR_MARGIN:
        return "agrees"
    if ratio.low > 1 - CLEAR_MARGIN or tested == "disagrees":
        return "disagrees"
    return "no difference"


def _fig5(rows: Sequence[Row]) -> list[Claim]:
    fig5 = select(rows, experiment="fig5")
    out: list[Claim] = []
    for route in sorted({r["route"] for r in fig5}):
        per = select(fig5, route=route)
        bt, opp = select(per, method="bt-opp"), select(per, method="opp")
        matched = pairs(bt, opp, ("method",))
        test = head_to_head(matched)
        both = paired_values(matched, capture_steps)
        out.append(
            Claim(
                "Fig. 5: BT-OPP's tracking is \"obviously\" better than OPP's",
                f"{route} route, all a, d, maps ({len(matched)} pairs)",
                f"catch rate BT-OPP {rate_text(bt)}, OPP {rate_text(opp)}; both caught "
                f"{both.pairs}: Wilcoxon on steps p = {p_text(both.p_value)} "
                f"(BT-OPP sooner {both.a_better}, later {both.b_better})",
                "sign test, caught before uncaught, then sooner, then nearer: "
                + tally(test, "BT-OPP", "OPP"),
                PAIRED_RULE,
                verdict(test),
            )
        )
    for route in sorted({r["route"] for r in fig5}):
        dists = sorted({r["distance"] for r in fig5})
        per = select(fig5, route=route, speed_ratio=1.0)
        near, far = select(per, distance=dists[0]), select(per, distance=dists[-1])
        if not near or not far:
            continue
        matched = pairs(far, near, ("distance",))
        test = paired_values(
            matched, lambda a, b: (-a["final_distance_cells"], -b["final_distance_cells"])
        )
        out.append(
            Claim(
                "Fig. 5: the final distance grows with the initial distance d",
                f"{route} route, a = 1, d = {dists[-1]} vs d = {dists[0]}, both methods",
                f"mean final distance d = {dists[0]}: {mean_of(near, 'final_distance_cells').text()}"
                f"; d = {dists[-1]}: {mean_of(far, 'final_distance_cells').text()} cells",
                "Wilcoxon on the paired final distances: "
                + tally(test, f"d = {dists[-1]} farther", f"d = {dists[0]} farther"),
                PAIRED_RULE,
                verdict(test),
            )
        )
    for route in sorted({r["route"] for r in fig5}):
        fast = [r for r in select(fig5, route=route, method="bt-opp") if r["speed_ratio"] >= 1.5]
        if not fast:
            continue
        caught = sum(r["outcome"] == "caught" for r in fast)
        out.append(
            Claim(
                "Fig. 5: with a ≥ 1.5 BT-OPP always catches the target",
                f"{route} route, a ≥ 1.5, all d, maps",
                f"catch rate {rate_text(fast)}",
                f"{len(fast) - caught} runs not caught",
                ALWAYS_RULE,
                "agrees" if caught == len(fast) else "disagrees",
            )
        )
    return out


def _fig7(rows: Sequence[Row]) -> list[Claim]:
    fig7 = select(rows, experiment="fig7")
    independent = select(rows, experiment="fig7_independent")
    counts = sorted({r["trackers"] for r in fig7})
    if len(counts) < 2:
        return []
    most = counts[-1]
    out: list[Claim] = []
    for a in sorted({r["speed_ratio"] for r in fig7}):
        one, many = (
            select(fig7, speed_ratio=a, trackers=1),
            select(fig7, speed_ratio=a, trackers=most),
        )
        matched = pairs(many, one, ("trackers", "vtbt"))
        test = head_to_head(matched)
        out.append(
            Claim(
                "Fig. 7: with the same a, more trackers catch the target sooner",
                f"{a_text(a)}, N = {most} vs N = 1, d = 20, weave",
                f"median capture step N = 1: {step_text(median_step(one))}; "
                f"N = {most}: {step_text(median_step(many))}",
                "sign test: " + tally(test, f"N = {most}", "N = 1"),
                PAIRED_RULE,
                verdict(test),
            )
        )
    for a in sorted({r["speed_ratio"] for r in fig7}):
        vt = select(fig7, speed_ratio=a, trackers=most)
        alone = select(independent, speed_ratio=a, trackers=most)
        matched = pairs(vt, alone, ("experiment", "vtbt"))
        if not matched:
            continue
        test = head_to_head(matched)
        out.append(
            Claim(
                "Fig. 7: the gain of more trackers is VTB-T's",
                f"{a_text(a)}, N = {most} with VTB-T vs the same {most} chasing alone",
                f"median capture step VTB-T {step_text(median_step(vt))}; "
                f"independent {step_text(median_step(alone))}",
                "sign test: " + tally(test, "VTB-T", "independent"),
                PAIRED_RULE,
                verdict(test),
            )
        )
    solo = select(fig7, trackers=1)
    ratios = sorted({r["speed_ratio"] for r in solo})
    for slow, fast in itertools.pairwise(ratios):
        matched = pairs(
            select(solo, speed_ratio=fast), select(solo, speed_ratio=slow), ("speed_ratio",)
        )
        test = head_to_head(matched)
        out.append(
            Claim(
                "Fig. 7: capture gets faster as a grows",
                f"N = 1, a = {fast:g} vs a = {slow:g}",
                f"median capture step {step_text(median_step(select(solo, speed_ratio=slow)))}"
                f" → {step_text(median_step(select(solo, speed_ratio=fast)))}",
                "sign test: " + tally(test, f"a = {fast:g}", f"a = {slow:g}"),
                PAIRED_RULE,
                verdict(test),
            )
        )
    return out


def _beyond(rows: Sequence[Row]) -> list[Claim]:
    beyond = select(rows, experiment="beyond")
    fig7 = select(rows, experiment="fig7", trackers=3)
    out: list[Claim] = []
    if not beyond or not fig7:
        return out
    prediction = select(beyond, prediction=True)
    hungarian = select(beyond, assignment="hungarian")
    for a in sorted({r["speed_ratio"] for r in beyond}):
        base = select(fig7, speed_ratio=a)
        pred = select(prediction, speed_ratio=a)
        matched = pairs(pred, base, ("experiment", "prediction"))
        test = head_to_head(matched)
        out.append(
            Claim(
                "earlier doc: target-motion prediction helps clearly",
                f"{a_text(a)}, N = 3 with VTB-T",
                f"median capture step {step_text(median_step(base))} → "
                f"{step_text(median_step(pred))}",
                "sign test: " + tally(test, "prediction", "paper"),
                PAIRED_RULE,
                verdict(test),
            )
        )
    matched = pairs(hungarian, fig7, ("experiment", "assignment"))
    test = head_to_head(matched)
    changed = sum(
        (a["outcome"], a["caught_step"], a["final_distance_cells"])
        != (b["outcome"], b["caught_step"], b["final_distance_cells"])
        for a, b in matched
    )
    out.append(
        Claim(
            "earlier doc: Hungarian slot assignment changes nothing",
            f"all a, N = 3 with VTB-T ({len(matched)} pairs)",
            f"{changed} of {len(matched)} runs end differently; median capture step "
            f"{step_text(median_step(fig7))} → {step_text(median_step(hungarian))}",
            "sign test: " + tally(test, "Hungarian", "paper"),
            NULL_RULE,
            "agrees" if test.p_value >= ALPHA else "disagrees",
        )
    )
    return out


def claims_table(found: Sequence[Claim]) -> Table:
    """The claims as one table."""
    table = Table(
        "The claims, tested",
        ("claim", "setting", "our figure (95 % interval)", "test", "verdict"),
        note=(
            "Verdict rules: paired comparisons — "
            + PAIRED_RULE
            + '; "always" claims — '
            + ALWAYS_RULE
            + "; claims of no effect — "
            + NULL_RULE
            + '; claims of a "clear" difference — '
            + CLEAR_RULE
            + ". Rates carry Wilson "
            "intervals, medians and means percentile-bootstrap intervals (2 000 resamples, "
            "seeded). Capture-step medians count uncaught runs as later than any capture. "
            "Tests are two-sided and not corrected for multiplicity: with this many rows, one "
            "or two verdicts at the 5 % edge could be chance."
        ),
    )
    for c in found:
        table.rows.append((c.claim, c.setting, c.figure, c.test, f"**{c.verdict}**"))
    return table


def verdict_counts(found: Sequence[Claim]) -> Table:
    """How many rows of the claims table agree, show no difference or disagree, per claim."""
    table = Table(
        "Verdicts at a glance",
        ("claim", "rows", "agrees", "no difference", "disagrees"),
    )
    order: dict[str, list[str]] = {}
    for c in found:
        order.setdefault(c.claim, []).append(c.verdict)
    for claim, verdicts in order.items():
        table.rows.append(
            (
                claim,
                str(len(verdicts)),
                *(str(verdicts.count(v)) for v in ("agrees", "no difference", "disagrees")),
            )
        )
    return table
