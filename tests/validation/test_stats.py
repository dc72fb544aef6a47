"""The statistics against values computed by hand (explicit sums of squares, closed forms, table values)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.stats import f as f_dist
from scipy.stats import studentized_range

from fatigue_auction.validation.analysis import figures, stats

A, B, C = [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]


def test_anova_hand_solved():
    # means 2, 5, 8; grand mean 5; SSB = 3 * (9 + 0 + 9) = 54; SSW = 3 * 2 = 6; F = (54/2) / (6/6) = 27.
    a = stats.anova({"a": A, "b": B, "c": C})
    assert (a.df_between, a.df_within) == (2, 6)
    assert a.ss_between == pytest.approx(54) and a.ss_within == pytest.approx(6)
    assert a.f == pytest.approx(27)
    # With df1 = 2 the F tail has a closed form: P(F > x) = (1 + 2x/df2)^(-df2/2) = 10^-3.
    assert a.p == pytest.approx(1e-3, rel=1e-9)
    assert a.eta_sq_partial == pytest.approx(54 / 60)


def test_anova_unequal_groups_explicit_sums():
    groups = {"x": [2.1, 3.4, 1.9, 5.0], "y": [4.4, 6.1, 5.2], "z": [3.3, 2.2, 4.8, 3.9, 4.1]}
    values = [v for g in groups.values() for v in g]
    grand = sum(values) / len(values)
    ssb = sum(len(g) * (sum(g) / len(g) - grand) ** 2 for g in groups.values())
    ssw = sum(sum((v - sum(g) / len(g)) ** 2 for v in g) for g in groups.values())
    k, n = len(groups), len(values)
    f = (ssb / (k - 1)) / (ssw / (n - k))
    a = stats.anova(groups)
    assert a.f == pytest.approx(f, rel=1e-12)
    assert a.p == pytest.approx(f_dist.sf(f, k - 1, n - k), rel=1e-9)
    assert a.eta_sq_partial == pytest.approx(ssb / (ssb + ssw), rel=1e-12)


def test_anova_degenerate():
    assert math.isnan(stats.anova({"only": [1.0, 2.0]}).f)
    assert math.isnan(stats.anova({"a": [1.0, 1.0], "b": [1.0, 1.0]}).eta_sq_partial)
    a = stats.anova({"a": [1.0, float("nan"), 3.0], "b": [4.0, 6.0]})  # NaN values are dropped
    assert a.df_within == 2


def test_tukey_equal_sizes_hand_solved():
    # MSE = 6 / 6 = 1, n = 3: standard error sqrt(MSE / n); CI = diff +- q(0.95; 3, 6) * se.
    t = stats.tukey({"a": A, "b": B, "c": C})
    se = math.sqrt(1 / 3)
    q = studentized_range.ppf(0.95, 3, 6)
    assert q == pytest.approx(4.339, abs=1e-3)  # table value of the studentized range
    expected = {("a", "b"): -3.0, ("a", "c"): -6.0, ("b", "c"): -3.0}
    assert [(r.a, r.b) for r in t.itertuples()] == list(expected)
    for r in t.itertuples():
        d = expected[(r.a, r.b)]
        assert r.diff == pytest.approx(d)
        assert (r.ci_low, r.ci_high) == pytest.approx((d - q * se, d + q * se), rel=1e-6)
        assert r.p == pytest.approx(studentized_range.sf(abs(d) / se, 3, 6), rel=1e-6)


def test_tukey_kramer_unequal_sizes():
    groups = {"x": [2.1, 3.4, 1.9, 5.0], "y": [4.4, 6.1, 5.2], "z": [3.3, 2.2, 4.8, 3.9, 4.1]}
    n = {k: len(v) for k, v in groups.items()}
    mean = {k: sum(v) / len(v) for k, v in groups.items()}
    df = sum(n.values()) - 3
    mse = sum(sum((x - mean[k]) ** 2 for x in v) for k, v in groups.items()) / df
    q = studentized_range.ppf(0.95, 3, df)
    for r in stats.tukey(groups).itertuples():
        se = math.sqrt(mse / 2 * (1 / n[r.a] + 1 / n[r.b]))
        d = mean[r.a] - mean[r.b]
        assert r.diff == pytest.approx(d, rel=1e-12)
        assert (r.ci_low, r.ci_high) == pytest.approx((d - q * se, d + q * se), rel=1e-6)
        assert r.p == pytest.approx(studentized_range.sf(abs(d) / se, 3, df), rel=1e-5)


def test_tukey_leaves_out_groups_without_variance_estimate():
    t = stats.tukey({"a": A, "one": [5.0], "c": C})
    assert [(r.a, r.b) for r in t.itertuples()] == [("a", "c")]
    assert stats.tukey({"a": A}).empty


def test_describe_t_interval():
    s = stats.describe(A)
    assert (s.n, s.mean, s.sd) == (3, pytest.approx(2.0), pytest.approx(1.0))
    half = 4.303 / math.sqrt(3)  # t(0.975, 2) = 4.303 (table)
    assert (s.ci_low, s.ci_high) == pytest.approx((2 - half, 2 + half), abs=1e-3)
    one = stats.describe([5.0, float("nan")])
    assert one.n == 1 and one.mean == 5.0 and math.isnan(one.sd) and math.isnan(one.ci_low)
    assert stats.describe([]).n == 0


def test_shapiro_three_values_closed_form():
    # n = 3: W = (a (x3 - x1))^2 / SS with a = 1/sqrt(2), p = 6/pi (asin sqrt(W) - asin sqrt(3/4)).
    x = [1.0, 2.0, 4.0]
    ss = sum((v - 7 / 3) ** 2 for v in x)
    w = (3 / math.sqrt(2)) ** 2 / ss
    p = 6 / math.pi * (math.asin(math.sqrt(w)) - math.asin(math.sqrt(0.75)))
    n, w_got, p_got = stats.shapiro(x)
    assert n == 3
    assert w_got == pytest.approx(w, rel=1e-4)
    assert p_got == pytest.approx(p, rel=1e-3)
    assert all(math.isnan(v) for v in stats.shapiro([1.0, 2.0])[1:])
    assert all(math.isnan(v) for v in stats.shapiro([3.0, 3.0, 3.0])[1:])


def test_format_p_never_hides_the_value():
    assert stats.format_p(0.0456) == "0.0456"
    assert stats.format_p(0.5) == "0.5"
    assert stats.format_p(0.001) == "0.001"
    assert stats.format_p(4e-4) == "4.00e-04"
    assert stats.format_p(1.75e-14) == "1.75e-14"
    assert stats.format_p(float("nan")) == "n/a"
    assert stats.format_p(0.0).startswith("0 (underflow")


@given(st.floats(min_value=1e-300, max_value=1.0))
def test_format_p_reads_back(p):
    text = stats.format_p(p)
    assert "<" not in text
    assert float(text) == pytest.approx(p, rel=6e-3)


def _episodes(values: dict[str, list[float]], metric: str = "m") -> pd.DataFrame:
    return pd.DataFrame([{"method": k, metric: v} for k, vs in values.items() for v in vs])


def test_verdicts():
    ep = _episodes({"baseline": [1.0, 1.1, 0.9, 1.0], "paper": [2.0, 2.1, 1.9, 2.0]})
    v = stats.verdict(ep, "m", +1, study_diff=1.0, methods=["baseline", "paper"])
    assert v.verdict == "confirmed" and v.diff == pytest.approx(1.0) and v.study_in_ci
    assert v.ci_low < 1.0 < v.ci_high and v.p < 1e-3
    assert stats.verdict(ep, "m", -1, 1.0, ["baseline", "paper"]).verdict == "opposite"
    assert stats.verdict(ep, "m", +1, 5.0, ["baseline", "paper"]).study_in_ci is False
    # method order does not change the sign of paper - baseline
    assert stats.verdict(ep, "m", +1, 1.0, ["paper", "baseline"]).diff == pytest.approx(1.0)
    same = _episodes({"baseline": [1.0, 2.0, 3.0], "paper": [1.1, 2.1, 2.9]})
    assert stats.verdict(same, "m", +1, 1.0, ["baseline", "paper"]).verdict == "not confirmed"
    alone = _episodes({"paper": [1.0, 2.0]})
    assert stats.verdict(alone, "m", +1, 1.0, ["paper"]).verdict == "not tested"


def test_tables_over_the_episode_frame():
    ep = _episodes({"a": A, "b": B, "c": C})
    anova = stats.anova_table(ep, ["m"], ["a", "b", "c"])
    assert anova.loc[0, "F"] == pytest.approx(27)
    assert len(stats.tukey_table(ep, ["m"], ["a", "b", "c"])) == 3
    assert stats.describe_table(ep, ["m"], ["a", "b", "c"])["mean"].tolist() == pytest.approx([2, 5, 8])
    assert stats.shapiro_table(ep, ["m"], ["a", "b", "c"])["W"].tolist() == pytest.approx([1, 1, 1])


def test_quantile_summary():
    q = stats.quantile_summary(np.arange(1, 101, dtype=float))
    assert q == pytest.approx({"n": 100, "min": 1.0, "p1": 1.99, "p10": 10.9, "median": 50.5})
    assert math.isnan(stats.quantile_summary([float("nan")])["median"])


def test_moving_average_and_slope():
    assert figures.moving_average(np.array([1.0, 2, 3, 4]), 2).tolist() == [1.0, 1.5, 2.5, 3.5]
    c = np.arange(2500)
    slope, intercept = figures.fatigue_slope(c, 0.2 + 1e-4 * np.minimum(c, 1000))  # flat after the window
    assert slope == pytest.approx(1e-4) and intercept == pytest.approx(0.2)


def test_tukey_p_at_scipys_floor_prints_as_the_floor():
    # Two groups of 1000 a thousand sds apart: ANOVA's p underflows, Tukey's stops at the error floor of
    # studentized_range.sf for k = 2, df = 1998 (the same value far beyond the data's range: a floor).
    rng = np.random.default_rng(0)
    groups = {"a": rng.normal(0, 1, 1000), "b": rng.normal(1000, 1, 1000)}
    assert stats.anova(groups).p < 1e-300
    (row,) = stats.tukey(groups).itertuples()
    floor = stats.tukey_p_floor(2, 1998)
    assert row.p_floor == floor
    assert studentized_range.sf(200.0, 2, 1998) == pytest.approx(floor, rel=1e-6)  # flat: no longer a tail
    assert 1e-12 < floor < 2e-12 and row.p <= floor  # scipy 1.17: 1.66e-12
    assert stats.format_p(row.p, row.p_floor) == "< 2e-12"


def test_format_p_floor_rounds_the_bound_up_and_leaves_larger_p_alone():
    assert stats.format_p(1e-13, 1.66e-12) == "< 2e-12"
    assert stats.format_p(2e-12, 2e-12) == "< 2e-12"
    assert stats.format_p(3e-12, 2.01e-12) == "3.00e-12"  # above the floor: the value as computed
    assert stats.format_p(0.0, 9.7e-12) == "< 1e-11"
    assert stats.format_p(0.0, 0.0).startswith("0 (underflow")  # no floor known: an exact 0 is an underflow
