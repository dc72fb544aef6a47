"""The particle filter of a person's 3CC-r parameters and state, against the FMU that plays the person."""

from __future__ import annotations

import numpy as np
import pytest

from fatigue_auction.fmus.bound_3ccr import parameters_of
from fatigue_auction.twin.estimator import Nominal, ObservationConfig, ParticleFilter
from fatigue_auction.twin.fatigue_setup import human_fatigue
from fatigue_auction.twin.scenario import ScenarioError, load_scenario

REGIONS = ["shoulder", "trunk"]
H = 0.1


def _nominal(scenario):
    op = human_fatigue(scenario, REGIONS, 0.2, None, None, False, "nominal")
    try:
        out = {}
        for r, u in op.units.items():
            p = parameters_of(u)
            out[r] = Nominal(p.F, p.R, p.r, p.fatigue_offset, p.rest_threshold)
        return out
    finally:
        op.close()


def _run(multipliers, cv, noise_sd, minutes=20, seed=3, plan=None):
    """A person with ``multipliers`` works an intermittent profile (30 s at TL 0.25 on the shoulder and 0.15 on
    the trunk, 30 s of rest); the filter gets the loads and a measurement every second. With ``plan``, also the
    person's own peak over it at the end (its FMUs' look-ahead)."""
    scenario = load_scenario()
    config = ObservationConfig(rate_hz=1.0, noise_sd=noise_sd)
    rng = np.random.default_rng(seed)
    pf = ParticleFilter(_nominal(scenario), dict.fromkeys(REGIONS, 0.0), cv, config, rng)
    person = human_fatigue(scenario, REGIONS, 0.2, None, None, False, "person", multipliers=multipliers)
    worst = 0.0
    try:
        for cycle in range(int(minutes * 600)):
            loads = {"shoulder": 0.25, "trunk": 0.15} if (cycle // 300) % 2 == 0 else {}
            person.set_loads(loads)
            pf.set_loads(person.project(loads))
            person.step(H)
            pf.advance(H)
            if (cycle + 1) % config.every(H) == 0:
                truth = person.region_fatigue()
                pf.update({r: f + noise_sd * rng.standard_normal() for r, f in truth.items()})
                mean = pf.fatigue() @ pf.weights
                worst = max(worst, *(abs(mean[i] - truth[r]) for i, r in enumerate(pf.regions)))
        peak = None if plan is None else person.predict_peaks([[(w, loads, d) for w, loads, d in plan]], H)[0]
        return pf, peak, worst
    finally:
        person.close()


def test_without_spread_or_noise_it_follows_the_truth():
    pf, _, worst = _run(dict.fromkeys("FRr", 1.0), cv=0.0, noise_sd=0.0, minutes=10)
    # The fast-controller process against the FMU's LD = LR = 10: within 2e-3 all along.
    assert worst < 2e-3
    assert np.allclose(pf.multipliers(), 1.0, atol=0.1)  # (the jitter only roughens around the truth)


@pytest.mark.parametrize("seed", [3, 4])
def test_with_spread_its_interval_brackets_what_the_data_identify(seed):
    """What 20 minutes of intermittent work identify: F (the rise at work), the rest recovery rate r R (the
    fall at rest) and the peak of the next task; R alone (the work steady state F TL / R, with a time constant
    of about 1 / R = 800 s) is hardly identified, and the filter is not asked to bracket it."""
    true = {"F": 1.35, "R": 0.75, "r": 1.25}
    plan = [(2.0, {"shoulder": 0.25, "trunk": 0.15}, 60.0)]
    pf, peak, worst = _run(true, cv=0.3, noise_sd=0.005, seed=seed, plan=plan)
    m = pf.multipliers()
    for name, values, want in (("F", m[:, 0], true["F"]), ("rR", m[:, 1] * m[:, 2], true["R"] * true["r"])):
        lo, hi = pf.quantile(values, 0.05), pf.quantile(values, 0.95)
        assert lo <= want <= hi, (name, lo, hi)
    # F well identified: its 90 % interval narrower than a third of the prior's (0.58 to 1.52)
    assert pf.quantile(m[:, 0], 0.95) - pf.quantile(m[:, 0], 0.05) < 0.3
    lo, hi = pf.peaks([plan], 0.05)[0], pf.peaks([plan], 0.95)[0]
    assert lo - 2e-3 <= peak <= hi + 2e-3  # (the process's own error, as above)
    assert hi - lo < 0.05  # (F alone spans 0.58 to 1.52 in the prior: a peak rise of 0.37 times that)
    assert worst < 0.02


def test_the_peak_quantile_is_the_particles_upper_quantile():
    scenario = load_scenario()
    pf = ParticleFilter(
        _nominal(scenario), dict.fromkeys(REGIONS, 0.05), 0.3, ObservationConfig(), np.random.default_rng(1)
    )
    plan = [(2.0, {"shoulder": 0.3}, 40.0)]
    low, high = pf.peaks([plan], 0.05)[0], pf.peaks([plan], 0.95)[0]
    # By hand, per particle: the shoulder's MF after 2 s of rest then 40 s of work at 0.3
    F, R, r = (pf.nominal["shoulder"].F, pf.nominal["shoulder"].R, pf.nominal["shoulder"].r)
    m = pf.multipliers()
    mf = 0.05 * np.exp(-r * m[:, 2] * R * m[:, 1] * 2.0)
    ss = F * m[:, 0] * 0.3 / (R * m[:, 1])
    mf = ss + (mf - ss) * np.exp(-R * m[:, 1] * 40.0)
    peak = np.maximum(0.2 + 0.8 * mf, 0.2 + 0.8 * 0.05)
    assert high == pytest.approx(np.quantile(peak, 0.95, method="inverted_cdf"), rel=1e-12)
    assert low == pytest.approx(np.quantile(peak, 0.05, method="inverted_cdf"), rel=1e-12)
    assert low < high


def test_bad_observations_are_refused_naming_the_key():
    with pytest.raises(ScenarioError, match=r"observation\.noise_sd: must be in \[0, 1\)"):
        load_scenario().with_overrides({"observation.noise_sd": -1.0}).section("observation", ObservationConfig)
