"""Power and force limiting: the transient-contact speed limit of ISO/TS 15066 Annex A (A.3-A.5) against hand
computation, the cap of the regions a robot can reach, and the scenario's data."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from fatigue_auction.twin.pfl import (
    PflParams,
    reduced_mass,
    robot_effective_mass,
    speed_cap,
    transient_speed_limit,
)
from fatigue_auction.twin.safety import classify_pfl
from fatigue_auction.twin.scenario import ScenarioError, load_scenario

PFL = PflParams.from_scenario()
# The reference's worked example: m_R = 12.5 kg (half of 21.9 kg moving mass plus 1.55 kg of payload and tool).
EXAMPLE = replace(PFL, payload_kg=1.0, tool_mass_kg=0.55)


def test_the_robots_effective_mass_is_half_its_moving_mass_plus_what_it_carries():
    assert robot_effective_mass(EXAMPLE) == pytest.approx(21.9 / 2 + 1.55) == pytest.approx(12.5)
    # The scenario's: the LR Mate's 21.9 kg moving mass, its rated 7 kg wrist payload (tool included).
    assert robot_effective_mass(PFL) == pytest.approx(10.95 + 7.0)
    assert reduced_mass(0.6, 12.5) == pytest.approx(0.6 * 12.5 / 13.1)


@pytest.mark.parametrize(
    ("region", "v_max"),
    [
        # hand: F_T = 2 x 140 N, k = 75 N/mm, m_H = 0.6 kg -> mu = 0.6 x 12.5 / 13.1 = 0.5725 kg,
        # v_max = 280 / sqrt(0.5725 x 75,000) = 1.3512 m/s (the reference: 1.35 m/s)
        ("hand", 280 / math.sqrt(0.6 * 12.5 / 13.1 * 75_000)),
        # chest: F_T = 2 x 140 N, k = 25 N/mm, m_H = 40 kg -> mu = 40 x 12.5 / 52.5 = 9.524 kg,
        # v_max = 280 / sqrt(9.524 x 25,000) = 0.5738 m/s (the reference: 0.57 m/s)
        ("chest", 280 / math.sqrt(40 * 12.5 / 52.5 * 25_000)),
    ],
)
def test_the_transient_speed_limit_is_the_annex_a_formula_by_hand(region, v_max):
    assert transient_speed_limit(region, EXAMPLE) == pytest.approx(v_max, rel=1e-12)
    assert round(transient_speed_limit(region, EXAMPLE), 2) == {"hand": 1.35, "chest": 0.57}[region]


def test_the_scenarios_lower_arm_limit_by_hand():
    # F_T = 2 x 160 N, k = 40 N/mm, m_H = 2 kg, m_R = 17.95 kg -> mu = 2 x 17.95 / 19.95 = 1.79950 kg,
    # v_max = 320 / sqrt(1.79950 x 40,000) = 1.19274 m/s
    assert transient_speed_limit("lower_arm", PFL) == pytest.approx(320 / math.sqrt(2 * 17.95 / 19.95 * 40_000))
    assert transient_speed_limit("lower_arm", PFL) == pytest.approx(1.19274, abs=1e-5)


def test_the_head_allows_no_transient_contact_and_the_cap_is_the_lowest_limit():
    assert transient_speed_limit("skull", PFL) == transient_speed_limit("face", PFL) == 0.0
    assert speed_cap(["hand", "lower_arm"], PFL) == (transient_speed_limit("lower_arm", PFL), "lower_arm")
    assert speed_cap(["hand", "chest", "skull"], PFL) == (0.0, "skull")
    with pytest.raises(ValueError, match="no body region"):
        speed_cap([], PFL)
    with pytest.raises(KeyError, match=r"pfl\.regions has no body region 'elbow'"):
        transient_speed_limit("elbow", PFL)


def test_a_partner_contact_is_intended_at_or_below_the_cap_and_a_collision_above():
    assert classify_pfl("safe", True, 0.0, 1.19) == "intended_contact"
    assert classify_pfl("throttled", True, 1.19, 1.19) == "intended_contact"
    assert classify_pfl("safe", True, 1.2, 1.19) == "collision"
    # Another human's verdict wins when it is worse; no partner contact leaves it alone.
    assert classify_pfl("separation_violation", True, 0.0, 1.19) == "separation_violation"
    assert classify_pfl("collision", True, 0.0, 1.19) == "collision"
    assert classify_pfl("throttled", False, 2.0, 1.19) == "throttled"


def test_bad_pfl_data_is_refused_naming_the_key():
    with pytest.raises(ScenarioError, match=r"pfl\.moving_mass_kg: must be > 0"):
        load_scenario().with_overrides({"pfl.moving_mass_kg": 0.0}).section("pfl", PflParams)
    with pytest.raises(ScenarioError, match=r"pfl\.regions\.hand\.spring_constant_n_per_mm: must be > 0"):
        load_scenario().with_overrides({"pfl.regions.hand.spring_constant_n_per_mm": -1.0}).section("pfl", PflParams)
