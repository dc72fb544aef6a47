"""Statistics over episodes: mean +- sd with a t confidence interval, one-way ANOVA with partial eta squared,
Tukey HSD, Shapiro-Wilk, and the verdict on each of the study's claims.

Every function takes plain arrays or the episode summary table (one row per episode, a ``method`` column) and
returns numbers as computed; :func:`format_p` is the one place a p-value becomes text.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike
from scipy import stats

ALPHA = 0.05  # significance level of the verdicts
CONFIDENCE = 0.95  # level of every confidence interval in the report
BASELINE, CHALLENGER = "baseline", "paper"  # the study compares its auction ("paper") with the static rules
# A studentized range far beyond any real separation. scipy computes Tukey's p as studentized_range.sf by
# numerical integration, whose value stops falling at an error floor that depends on the groups and degrees
# of freedom (about 1e-15 to 2e-11; 1.7e-12 for two groups and ~2000 df): a p at or below sf at this range is
# that floor, not a measured value.
FAR_RANGE = 1e3


@dataclass(frozen=True)
class Summary:
    """Mean +- sd (ddof 1) of ``n`` values, and the two-sided t confidence interval of the mean."""

    n: int
    mean: float
    sd: float
    ci_low: float
    ci_high: float


@dataclass(frozen=True)
class Anova:
    """One-way ANOVA of one metric across methods. With one factor, partial eta squared equals eta squared:
    ``ss_between / (ss_between + ss_within)``."""

    f: float
    p: float
    df_between: int
    df_within: int
    ss_between: float
    ss_within: float
    eta_sq_partial: float


def _clean(values: ArrayLike) -> np.ndarray:
    x = np.asarray(values, dtype=float)
    return x[np.isfinite(x)]


def describe(values: ArrayLike, confidence: float = CONFIDENCE) -> Summary:
    """Mean, sd and the t-distribution confidence interval of the finite entries of ``values``."""
    x = _clean(values)
    n = int(x.size)
    if n == 0:
        return Summary(0, math.nan, math.nan, math.nan, math.nan)
    mean = float(x.mean())
    if n == 1:
        return Summary(1, mean, math.nan, math.nan, math.nan)
    sd = float(x.std(ddof=1))
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1)) * sd / math.sqrt(n)
    return Summary(n, mean, sd, mean - half, mean + half)


def anova(groups: Mapping[str, ArrayLike]) -> Anova:
    """One-way ANOVA (``scipy.stats.f_oneway``) over the groups with at least one finite value; NaN where the
    test is undefined (fewer than two groups, no residual degrees of freedom, or no variance at all)."""
    samples = [x for x in (_clean(v) for v in groups.values()) if x.size]
    k, n = len(samples), sum(x.size for x in samples)
    if k < 2 or n - k < 1:
        return Anova(math.nan, math.nan, k - 1, n - k, math.nan, math.nan, math.nan)
    grand = np.concatenate(samples).mean()
    ss_between = float(sum(x.size * (x.mean() - grand) ** 2 for x in samples))
    ss_within = float(sum(((x - x.mean()) ** 2).sum() for x in samples))
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")  # constant input: scipy warns and returns NaN or inf, which we keep
        result = stats.f_oneway(*samples)
    total = ss_between + ss_within
    eta = ss_between / total if total > 0 else math.nan
    return Anova(float(result.statistic), float(result.pvalue), k - 1, n - k, ss_between, ss_within, eta)


@functools.cache
def tukey_p_floor(k: int, df: int) -> float:
    """The smallest Tukey p-value scipy can compute for ``k`` groups and ``df`` residual degrees of freedom:
    ``studentized_range.sf`` at :data:`FAR_RANGE`, where it has settled on its integration error (for few
    degrees of freedom the true tail is still above it there, and the bound is then that true value)."""
    return float(stats.studentized_range.sf(FAR_RANGE, k, df))


def tukey(groups: Mapping[str, ArrayLike], confidence: float = CONFIDENCE) -> pd.DataFrame:
    """Tukey HSD (``scipy.stats.tukey_hsd``) for every pair of groups ``a < b`` in the given order: columns
    ``a``, ``b``, ``diff`` (mean of a minus mean of b), ``ci_low``, ``ci_high``, ``p``, and ``p_floor`` (the
    :func:`tukey_p_floor` of this test: a ``p`` at or below it is printed as the bound). Groups with fewer
    than two finite values are left out (no variance to pool from them)."""
    names = [name for name, v in groups.items() if _clean(v).size >= 2]
    columns = ["a", "b", "diff", "ci_low", "ci_high", "p", "p_floor"]
    if len(names) < 2:
        return pd.DataFrame(columns=columns)
    samples = [_clean(groups[name]) for name in names]
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        result = stats.tukey_hsd(*samples)
        ci = result.confidence_interval(confidence_level=confidence)
    low, high = np.asarray(ci.low), np.asarray(ci.high)  # (scipy-stubs type them as scalars)
    floor = tukey_p_floor(len(samples), sum(x.size for x in samples) - len(samples))
    rows = [
        (names[i], names[j], result.statistic[i, j], low[i, j], high[i, j], result.pvalue[i, j], floor)
        for i in range(len(names))
        for j in range(i + 1, len(names))
    ]
    return pd.DataFrame(rows, columns=columns).astype(dict.fromkeys(columns[2:], float))


def shapiro(values: ArrayLike) -> tuple[int, float, float]:
    """``(n, W, p)`` of the Shapiro-Wilk test; W and p are NaN below three values or without variance."""
    x = _clean(values)
    if x.size < 3 or np.ptp(x) == 0:
        return int(x.size), math.nan, math.nan
    result = stats.shapiro(x)
    return int(x.size), float(result.statistic), float(result.pvalue)


def format_p(p: float | None, floor: float = 0.0) -> str:
    """A p-value as computed: three significant digits, scientific notation below 0.001, never a bound
    except at the test's numerical ``floor`` (e.g. :func:`tukey_p_floor`), printed as "< floor" with the
    floor rounded up to one digit, or for an exact 0.0 (the computation underflowed double precision)."""
    if p is None or not math.isfinite(p):
        return "n/a"
    if floor > 0 and p <= floor:
        exponent = math.floor(math.log10(floor))
        digit = math.ceil(floor / 10.0**exponent * (1 - 1e-12))  # (1e-12: 2e-12 itself stays 2e-12)
        if digit == 10:
            digit, exponent = 1, exponent + 1
        return f"< {digit}e{exponent:03d}" if exponent < 0 else f"< {digit}e{exponent}"
    if p == 0.0:
        return "0 (underflow, < 1e-300)"
    if p < 1e-3:
        return f"{p:.2e}"
    return f"{p:.3g}"


# ------------------------------------------------------------------------------------ over the episode table


def groups_of(episodes: pd.DataFrame, metric: str, methods: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    """``method -> values of metric`` (finite values only), methods in the given order (default: sorted)."""
    methods = list(methods) if methods is not None else sorted(episodes["method"].unique())
    return {m: _clean(episodes.loc[episodes["method"] == m, metric]) for m in methods}


def describe_table(episodes: pd.DataFrame, metrics: Sequence[str], methods: Sequence[str]) -> pd.DataFrame:
    """One row per (metric, method): ``n``, ``mean``, ``sd``, ``ci_low``, ``ci_high``."""
    rows = []
    for metric in metrics:
        for method, x in groups_of(episodes, metric, methods).items():
            s = describe(x)
            rows.append(
                {
                    "metric": metric,
                    "method": method,
                    "n": s.n,
                    "mean": s.mean,
                    "sd": s.sd,
                    "ci_low": s.ci_low,
                    "ci_high": s.ci_high,
                }
            )
    return pd.DataFrame(rows, columns=["metric", "method", "n", "mean", "sd", "ci_low", "ci_high"])


def anova_table(episodes: pd.DataFrame, metrics: Sequence[str], methods: Sequence[str]) -> pd.DataFrame:
    rows = []
    for metric in metrics:
        a = anova(groups_of(episodes, metric, methods))
        rows.append(
            {
                "metric": metric,
                "F": a.f,
                "df_between": a.df_between,
                "df_within": a.df_within,
                "p": a.p,
                "eta_sq_partial": a.eta_sq_partial,
            }
        )
    return pd.DataFrame(rows, columns=["metric", "F", "df_between", "df_within", "p", "eta_sq_partial"])


def tukey_table(episodes: pd.DataFrame, metrics: Sequence[str], methods: Sequence[str]) -> pd.DataFrame:
    frames = [tukey(groups_of(episodes, metric, methods)).assign(metric=metric) for metric in metrics]
    frames = [f for f in frames if not f.empty]
    columns = ["metric", "a", "b", "diff", "ci_low", "ci_high", "p", "p_floor"]
    return pd.concat(frames, ignore_index=True)[columns] if frames else pd.DataFrame(columns=columns)


def shapiro_table(episodes: pd.DataFrame, metrics: Sequence[str], methods: Sequence[str]) -> pd.DataFrame:
    rows = []
    for metric in metrics:
        for method, x in groups_of(episodes, metric, methods).items():
            n, w, p = shapiro(x)
            rows.append({"metric": metric, "method": method, "n": n, "W": w, "p": p})
    return pd.DataFrame(rows, columns=["metric", "method", "n", "W", "p"])


@dataclass(frozen=True)
class Verdict:
    """The study's claim that ``CHALLENGER`` beats ``BASELINE`` on ``metric`` (``direction`` +1: higher is
    better), tested with Tukey HSD. ``verdict``: confirmed (significant, right direction), opposite
    (significant, wrong direction), not confirmed (not significant), or not tested (a method or data missing).
    ``study_in_ci``: whether the study's own difference lies in the measured confidence interval."""

    metric: str
    direction: int
    study_diff: float
    diff: float
    ci_low: float
    ci_high: float
    p: float
    verdict: str
    study_in_ci: bool | None
    p_floor: float = 0.0  # Tukey's numerical floor for this test (see tukey_p_floor)


def verdict(
    episodes: pd.DataFrame, metric: str, direction: int, study_diff: float, methods: Sequence[str], alpha: float = ALPHA
) -> Verdict:
    """The verdict on one claim; Tukey's test uses every method present, as in the statistics tables."""
    pair = tukey(groups_of(episodes, metric, methods))
    row = pair[(pair["a"] == CHALLENGER) & (pair["b"] == BASELINE)]
    sign = 1.0
    if row.empty:  # the pair came in the other order
        row, sign = pair[(pair["a"] == BASELINE) & (pair["b"] == CHALLENGER)], -1.0
    if row.empty:
        return Verdict(metric, direction, study_diff, math.nan, math.nan, math.nan, math.nan, "not tested", None)
    r = row.iloc[0]
    diff = sign * r["diff"]
    low, high = sorted((sign * r["ci_low"], sign * r["ci_high"]))
    p = float(r["p"])
    word = "not confirmed"
    if math.isfinite(p) and p < alpha:
        word = "confirmed" if diff * direction > 0 else "opposite"
    inside = bool(low <= study_diff <= high) if math.isfinite(study_diff) and math.isfinite(low) else None
    return Verdict(
        metric, direction, study_diff, float(diff), float(low), float(high), p, word, inside, float(r["p_floor"])
    )


def quantile_summary(values: ArrayLike, quantiles: Sequence[float] = (0.0, 0.01, 0.10, 0.5)) -> dict[str, float]:
    """``n`` and the given quantiles (linear interpolation) of the finite values; names ``min``, ``p1``, ..."""
    x = _clean(values)
    out: dict[str, float] = {"n": float(x.size)}
    for q in quantiles:
        name = "min" if q == 0 else ("median" if q == 0.5 else ("max" if q == 1 else f"p{100 * q:g}"))
        out[name] = float(np.quantile(x, q)) if x.size else math.nan
    return out
