"""The detail tables beside the paper reproduction's claims: Fig. 5's catch rates, Fig. 7 per
tracker count, what makes a difference (flight, prior map, planners), the budget axis and the
efficiency ratio. Each returns a ``paper_markdown.Table``.
"""

from __future__ import annotations

from collections.abc import Sequence

from paper_markdown import Table, a_text, p_text, short_tally
from paper_pairs import (
    Row,
    catch_rate,
    head_to_head,
    median_of,
    median_step,
    pairs,
    select,
    step_text,
)
from paper_stats import verdict

_SIZES = {"paper": "120 × 60", "large": "240 × 120"}


def catch_rate_table(rows: Sequence[Row]) -> Table:
    """Fig. 5's catch rate and median capture step per route, method and a."""
    fig5 = select(rows, experiment="fig5")
    ratios = sorted({r["speed_ratio"] for r in fig5})
    table = Table(
        "Fig. 5 runs: catch rate and median capture step per a (1 tracker, all d and maps)",
        ("route", "method", *[a_text(a) for a in ratios]),
    )
    for route in sorted({r["route"] for r in fig5}):
        for method in ("bt-opp", "opp"):
            cells = []
            for a in ratios:
                sel = select(fig5, route=route, method=method, speed_ratio=a)
                cells.append(
                    f"{catch_rate(sel).text(0, percent=True)}; {step_text(median_step(sel))}"
                )
            table.rows.append((route, method.upper(), *cells))
    return table


def fig7_table(rows: Sequence[Row]) -> Table:
    """Fig. 7 per N and a: median capture step, against N = 1 and against the same N alone,
    and where the captures happen."""
    fig7 = select(rows, experiment="fig7")
    independent = select(rows, experiment="fig7_independent")
    table = Table(
        "Fig. 7 in detail (d = 20, weave route, BT-OPP; VTB-T for N > 1)",
        (
            "N",
            "a",
            "median capture step",
            "vs N = 1 (better / worse / equal, p)",
            "vs the same N without VTB-T",
            "captures in the open area",
        ),
        note=(
            "Trackers start in a column 4 cells apart centred on the target's row, so for odd N "
            'one tracker starts exactly where the single tracker does. "Without VTB-T" is the '
            "control: the same trackers from the same starts, each chasing the target itself."
        ),
    )
    for n in sorted({r["trackers"] for r in fig7}):
        for a in sorted({r["speed_ratio"] for r in fig7}):
            sel = select(fig7, trackers=n, speed_ratio=a)
            vs_one = "—"
            vs_alone = "—"
            if n > 1:
                t = head_to_head(
                    pairs(sel, select(fig7, trackers=1, speed_ratio=a), ("trackers", "vtbt"))
                )
                vs_one = short_tally(t)
                alone = select(independent, trackers=n, speed_ratio=a)
                if alone:
                    t = head_to_head(pairs(sel, alone, ("experiment", "vtbt")))
                    vs_alone = short_tally(t)
            caught = [r for r in sel if r["outcome"] == "caught"]
            open_ = sum(r["capture_area"] == "open" for r in caught)
            where = f"{open_} of {len(caught)}" if caught else "—"
            table.rows.append(
                (str(n), f"{a:g}", step_text(median_step(sel)), vs_one, vs_alone, where)
            )
    return table


def differences_table(rows: Sequence[Row]) -> Table:
    """What does make a difference: flight, prior map, planner set (paired comparisons)."""
    fig5 = select(rows, experiment="fig5", route="weave")
    ablation = select(rows, experiment="ablation")
    ratios = tuple(sorted({r["speed_ratio"] for r in ablation}))
    base = [r for r in fig5 if r["speed_ratio"] in ratios]
    table = Table(
        "What makes a difference (weave route, a = "
        + ", ".join(f"{a:g}" for a in ratios)
        + ", all d and maps, 1 tracker)",
        (
            "comparison (A vs B)",
            "what differs",
            "A better / B better / equal",
            "sign test p",
            "reading",
        ),
        note=(
            "OPP/mtdstar-with-map is BT-OPP's tree with MT-D* Lite in every area and the prior "
            "map: against OPP only the prior map differs; against BT-OPP only the planners "
            "(Straight in the open area, I-ARA* in the known area)."
        ),
    )
    cc = [r for r in ablation if r["following"] == "cell_centres"]
    with_map = select(ablation, planners="mtdstar")
    comparisons = [
        (
            "BT-OPP vs OPP, any-angle flight",
            "the method",
            select(base, method="bt-opp"),
            select(base, method="opp"),
            ("method",),
        ),
        (
            "BT-OPP vs OPP, cell-by-cell flight",
            "the method",
            select(cc, method="bt-opp"),
            select(cc, method="opp"),
            ("method",),
        ),
        (
            "BT-OPP any-angle vs cell-by-cell",
            "the flight",
            select(base, method="bt-opp"),
            select(cc, method="bt-opp"),
            ("experiment", "following"),
        ),
        (
            "OPP any-angle vs cell-by-cell",
            "the flight",
            select(base, method="opp"),
            select(cc, method="opp"),
            ("experiment", "following"),
        ),
        (
            "MT-D* Lite with the prior map vs OPP",
            "the prior map",
            with_map,
            select(base, method="opp"),
            ("experiment", "method", "planners"),
        ),
        (
            "BT-OPP vs MT-D* Lite with the prior map",
            "the planners",
            select(base, method="bt-opp"),
            with_map,
            ("experiment", "planners"),
        ),
    ]
    for name, what, a_rows, b_rows, differ in comparisons:
        matched = pairs(a_rows, b_rows, differ)
        if not matched:
            continue
        t = head_to_head(matched)
        reading = verdict(t)
        word = {"agrees": "A better", "disagrees": "B better", "no difference": "no difference"}[
            reading
        ]
        table.rows.append(
            (name, what, f"{t.a_better} / {t.b_better} / {t.ties}", p_text(t.p_value), word)
        )
    return table


def budget_table(rows: Sequence[Row]) -> Table:
    """The budget axis: per map and expansions per tick, each variant's catch rate, median
    capture step, planning work and budget-exhausted decisions, and paired tests."""
    budget = select(rows, experiment="budget")
    maps = ", ".join(
        f"{len({r['seed'] for r in select(budget, map=m)})} maps on {_SIZES[m]}"
        for m in ("paper", "large")
        if select(budget, map=m)
    )
    shape = ", ".join(sorted({f"{a_text(r['speed_ratio'])}, d = {r['distance']}" for r in budget}))
    table = Table(
        f"Budget axis (1 tracker, {shape}, weave route; {maps})",
        (
            "map",
            "expansions / tick",
            "variant",
            "catch rate",
            "median capture step",
            "mean / max expansions per decision",
            "decisions out of budget",
            "vs BT-OPP (better / worse / equal, p)",
        ),
        note=(
            "Variants: BT-OPP (Straight / I-ARA* / MT-D* Lite by area, prior map), OPP (MT-D* "
            "Lite everywhere, no prior map), BT-OPP/astar (plain A* in every area, prior map). "
            "A decision out of budget keeps the previous path (the planner resumes next tick)."
        ),
    )
    for map_name in ("paper", "large"):
        for b in sorted({r["expansions"] for r in select(budget, map=map_name)}):
            here = select(budget, map=map_name, expansions=b)
            ref = select(here, method="bt-opp", planners="paper")
            for method, planners in (("bt-opp", "paper"), ("opp", "paper"), ("bt-opp", "astar")):
                sel = select(here, method=method, planners=planners)
                if not sel:
                    continue
                vs = "—"
                if (method, planners) != ("bt-opp", "paper"):
                    vs = short_tally(head_to_head(pairs(sel, ref, ("method", "planners"))))
                mean_exp = sum(float(r["mean_expansions"]) for r in sel) / len(sel)
                max_exp = max(int(r["max_expansions"]) for r in sel)
                share = sum(float(r["budget_exhausted_share"]) for r in sel) / len(sel)
                table.rows.append(
                    (
                        _SIZES[map_name],
                        f"{b:,}".replace(",", " "),
                        sel[0]["method"] if planners == "paper" else f"{method}/{planners}",
                        catch_rate(sel).text(0, percent=True),
                        step_text(median_step(sel)),
                        f"{mean_exp:.1f} / {max_exp}",
                        f"{share:.1%}",
                        vs,
                    )
                )
    return table


def efficiency_table(rows: Sequence[Row]) -> Table:
    """Median efficiency (capture step / clairvoyant bound) per group, bootstrap interval."""
    groups = [
        ("BT-OPP, 1 tracker (Fig. 5 runs)", select(rows, experiment="fig5", method="bt-opp")),
        ("OPP, 1 tracker (Fig. 5 runs)", select(rows, experiment="fig5", method="opp")),
        (
            "BT-OPP + VTB-T, N > 1 (Fig. 7 runs)",
            [r for r in select(rows, experiment="fig7") if r["trackers"] > 1],
        ),
    ]
    table = Table(
        "Efficiency: capture step / clairvoyant bound (caught runs; 1 = as early as possible)",
        ("group", "caught runs", "median efficiency"),
        note=(
            "The bound credits every tracker with the shortest any-angle flight to the target, "
            "so VTB-T's supports, sent to virtual targets on purpose, raise the ratio."
        ),
    )
    for name, sel in groups:
        med = median_of(sel, "efficiency")
        caught = sum(r["outcome"] == "caught" for r in sel)
        table.rows.append((name, str(caught), med.text(3) if med else "—"))
    return table
