"""The statistics of the paper reproduction: intervals, paired tests, the verdict rule and the
rule that picks a figure's example seed.

Standard library only, so the numbers do not depend on a SciPy version:

* ``wilson`` — the Wilson score interval of a rate k/n;
* ``bootstrap`` — a percentile bootstrap interval of a median or mean, from a seeded RNG
  (the same values give the same interval on every machine);
* ``sign_test`` — the exact two-sided binomial test on the wins and losses of paired runs;
* ``wilcoxon`` — the two-sided Wilcoxon signed-rank test on paired differences (zeros dropped,
  tied magnitudes get mid-ranks; the exact permutation distribution up to ``EXACT_MAX_N``
  non-zero pairs, the normal approximation with tie and continuity correction above);
* ``verdict`` — the words a claims table uses, from a test's p-value and direction;
* ``median_seed`` — the example seed of a figure, chosen by capture step, never by outcome.
"""

from __future__ import annotations

import math
import random
import statistics
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

__all__ = [
    "ALPHA",
    "BOOTSTRAP_RESAMPLES",
    "EXACT_MAX_N",
    "Interval",
    "PairedTest",
    "bootstrap",
    "median_seed",
    "sign_test",
    "verdict",
    "wilcoxon",
    "wilson",
]

#: Two-sided significance level of every verdict.
ALPHA = 0.05
#: z for a two-sided 95 % interval.
Z_95 = 1.959963984540054
#: Resamples per bootstrap interval.
BOOTSTRAP_RESAMPLES = 2000
#: Up to this many non-zero differences the Wilcoxon p-value is exact.
EXACT_MAX_N = 60

Verdict = Literal["agrees", "no difference", "disagrees"]


@dataclass(frozen=True)
class Interval:
    """A point estimate with a 95 % interval."""

    estimate: float
    low: float
    high: float

    def text(self, digits: int = 1, percent: bool = False) -> str:
        """``"76 % [62, 86]"`` or ``"115.5 [98, 130]"``."""
        scale, unit = (100.0, " %") if percent else (1.0, "")
        e, lo, hi = (round(v * scale, digits) for v in (self.estimate, self.low, self.high))
        return f"{_num(e)}{unit} [{_num(lo)}, {_num(hi)}]"


def _num(value: float) -> str:
    return f"{value:g}" if value == int(value) else f"{value}"


def wilson(successes: int, trials: int) -> Interval:
    """The rate ``successes / trials`` with its 95 % Wilson score interval.

    Raises:
        ValueError: no trials, or successes outside ``0..trials``.
    """
    if trials <= 0 or not 0 <= successes <= trials:
        raise ValueError(f"need 0 <= successes <= trials and trials > 0, got {successes}/{trials}")
    p = successes / trials
    z2 = Z_95 * Z_95
    centre = (p + z2 / (2 * trials)) / (1 + z2 / trials)
    half = Z_95 * math.sqrt(p * (1 - p) / trials + z2 / (4 * trials * trials)) / (1 + z2 / trials)
    # At k = 0 or k = n the closed form lands on the edge up to rounding; pin it there.
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return Interval(p, low, high)


def bootstrap(
    values: Sequence[float],
    statistic: Callable[[Sequence[float]], float] = statistics.median,
    *,
    seed: int = 0,
    resamples: int = BOOTSTRAP_RESAMPLES,
) -> Interval:
    """``statistic(values)`` with a 95 % percentile bootstrap interval.

    The resampling RNG is ``random.Random(seed)``: the same values and seed give the same
    interval, bit for bit.

    Raises:
        ValueError: no values.
    """
    if not values:
        raise ValueError("bootstrap of no values")
    data = list(values)
    rng = random.Random(seed)
    n = len(data)
    stats = sorted(statistic([data[rng.randrange(n)] for _ in range(n)]) for _ in range(resamples))
    low = stats[math.floor(0.025 * (resamples - 1))]
    high = stats[math.ceil(0.975 * (resamples - 1))]
    return Interval(float(statistic(data)), float(low), float(high))


@dataclass(frozen=True)
class PairedTest:
    """A paired comparison of A against B.

    Attributes:
        test: ``"sign"`` or ``"wilcoxon"``.
        a_better: pairs where A did better.
        b_better: pairs where B did better.
        ties: pairs with no difference (left out of the test).
        p_value: two-sided p-value (1.0 when every pair ties).
    """

    test: str
    a_better: int
    b_better: int
    ties: int
    p_value: float

    @property
    def pairs(self) -> int:
        """All pairs, ties included."""
        return self.a_better + self.b_better + self.ties

    def text(self) -> str:
        """``"A better 34, B better 2, equal 14; sign test p = 1.2e-08"``."""
        return (
            f"A better {self.a_better}, B better {self.b_better}, equal {self.ties}; "
            f"{self.test} p = {_p(self.p_value)}"
        )


def _p(p: float) -> str:
    return f"{p:.2g}" if p < 0.001 else f"{p:.3f}"


def _log_binom_pmf(k: int, n: int) -> float:
    return math.lgamma(n + 1) - math.lgamma(k + 1) - math.lgamma(n - k + 1) - n * math.log(2.0)


def sign_test(a_better: int, b_better: int, ties: int = 0) -> PairedTest:
    """The exact two-sided sign test: under no difference, wins ~ Binomial(wins + losses, 1/2).

    Raises:
        ValueError: a negative count.
    """
    if min(a_better, b_better, ties) < 0:
        raise ValueError("counts must be >= 0")
    n = a_better + b_better
    if n == 0:
        return PairedTest("sign", 0, 0, ties, 1.0)
    k = min(a_better, b_better)
    tail = sum(math.exp(_log_binom_pmf(i, n)) for i in range(k + 1))
    return PairedTest("sign", a_better, b_better, ties, min(1.0, 2.0 * tail))


def wilcoxon(differences: Sequence[float]) -> PairedTest:
    """The two-sided Wilcoxon signed-rank test on ``a - b`` per pair, where a positive
    difference means A did better (the caller orients them)."""
    nonzero = [d for d in differences if d != 0]
    ties = len(differences) - len(nonzero)
    a_better = sum(d > 0 for d in nonzero)
    b_better = len(nonzero) - a_better
    n = len(nonzero)
    if n == 0:
        return PairedTest("wilcoxon", 0, 0, ties, 1.0)
    ranks = _mid_ranks([abs(d) for d in nonzero])
    w_plus = sum(r for r, d in zip(ranks, nonzero, strict=True) if d > 0)
    if n <= EXACT_MAX_N:
        p = _exact_signed_rank_p(ranks, w_plus)
    else:
        mean = n * (n + 1) / 4
        tie_term = sum(t**3 - t for t in _tie_sizes([abs(d) for d in nonzero])) / 48
        sd = math.sqrt(n * (n + 1) * (2 * n + 1) / 24 - tie_term)
        z = (abs(w_plus - mean) - 0.5) / sd if sd > 0 else 0.0
        p = math.erfc(max(z, 0.0) / math.sqrt(2.0))
    return PairedTest("wilcoxon", a_better, b_better, ties, min(1.0, p))


def _mid_ranks(values: Sequence[float]) -> list[float]:
    order = sorted(range(len(values)), key=lambda i: values[i])
    ranks = [0.0] * len(values)
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and values[order[j + 1]] == values[order[i]]:
            j += 1
        for k in range(i, j + 1):
            ranks[order[k]] = (i + j) / 2 + 1
        i = j + 1
    return ranks


def _tie_sizes(values: Sequence[float]) -> list[int]:
    counts: dict[float, int] = {}
    for v in values:
        counts[v] = counts.get(v, 0) + 1
    return [c for c in counts.values() if c > 1]


def _exact_signed_rank_p(ranks: Sequence[float], w_plus: float) -> float:
    """P(|W+ - mean| >= |w_plus - mean|) over the 2^n sign flips, ranks as given (mid-ranks are
    halves, so doubled they are integers and the distribution is a count table)."""
    doubled = [round(2 * r) for r in ranks]
    total = sum(doubled)
    counts = [0] * (total + 1)
    counts[0] = 1
    for r in doubled:
        for s in range(total, r - 1, -1):
            counts[s] += counts[s - r]
    observed = round(2 * w_plus)
    # The distribution is symmetric about total / 2: count both tails as far out as observed.
    distance = abs(2 * observed - total)
    extreme = sum(c for s, c in enumerate(counts) if abs(2 * s - total) >= distance)
    return math.ldexp(extreme, -len(doubled))


def verdict(test: PairedTest, paper_says_a_better: bool = True) -> Verdict:
    """The claims table's words: ``agrees`` when the test rejects "no difference" at ``ALPHA``
    in the paper's direction, ``disagrees`` when it rejects the other way, else
    ``no difference``."""
    if test.p_value >= ALPHA or test.a_better == test.b_better:
        return "no difference"
    a_won = test.a_better > test.b_better
    return "agrees" if a_won == paper_says_a_better else "disagrees"


def median_seed(capture_steps: Mapping[int, int | None]) -> int:
    """The example seed of a figure: the seed whose capture step is the median of all seeds.

    Uncaught runs rank after every capture; equal steps rank by seed; with an even count the
    lower median is taken. The rule looks at the capture step only, never at which method won.

    Raises:
        ValueError: no seeds.
    """
    if not capture_steps:
        raise ValueError("no seeds to choose from")
    ranked = sorted(
        capture_steps,
        key=lambda s: (capture_steps[s] is None, capture_steps[s] or 0, s),
    )
    return ranked[(len(ranked) - 1) // 2]
