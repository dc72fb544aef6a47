"""No unintended contact in the shift cell: shift episodes of every method, with and without the shield, have
no collision cycle, and the same episodes collide once the station interlock trusts the commanded pose again
(a robot sent home counted home at once, and given work from there while its arm is still on the way).

The cycle classes the cell logged agree with the contacts recomputed from the logged distances and speeds
(two paths to one answer), so the summary's safety figures trace back to the tables."""

from __future__ import annotations

import numpy as np
import pytest

from fatigue_auction.twin.cycle_class import CYCLE_CLASSES
from fatigue_auction.twin.master import Episode, EpisodeOptions
from fatigue_auction.twin.methods import METHODS
from fatigue_auction.twin.scenario import load_scenario
from fatigue_auction.validation.analysis.metrics import contacts

SHIFT = load_scenario("shift")
FASTEN_ONLY = load_scenario("shift_fasten_only")  # the cell's first layout: robot 1 serves fasten only
COLLISION = CYCLE_CLASSES.index("collision")
INTENDED = CYCLE_CLASSES.index("intended_contact")
# An episode of the first layout in which, with the interlock trusting the commanded pose, threshold's robot 0 is
# sent home from part_transfer and an operator reaches into its arm, still at the pose (from t = 985 s on).
SEED, SHORT_S = 11, 1200.0


def classes(method: str, seconds: float, seed: int = SEED, scenario=SHIFT) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    ep = Episode(scenario, EpisodeOptions(method=method, seed=seed, cycles=round(seconds * 10)))
    cycles = ep.run().columns
    return np.asarray(cycles["cycle_class"]), cycles


def trust_the_commanded_pose(monkeypatch) -> None:
    """The interlock as it was: an arm is where it was last sent (its target), a robot takes work at once."""
    from fatigue_auction.twin.cell.core import Cell
    from fatigue_auction.twin.floor import Floor

    monkeypatch.setattr(Cell, "robot_places", lambda self, robot: (self.robot_states[robot].station,))
    monkeypatch.setattr(Floor, "_parking", lambda self, agent: False)


def check_the_classes_against_the_distances(klass: np.ndarray, cycles: dict[str, np.ndarray]) -> None:
    touch = contacts(cycles)
    np.testing.assert_array_equal(klass == COLLISION, touch["unintended"] | touch["above_pfl"])
    # An intended contact is classed so unless something worse happened in the same cycle.
    assert np.all(touch["intended"][klass == INTENDED])


def test_a_short_shift_of_threshold_has_no_collision_unless_the_interlock_trusts_commands(monkeypatch):
    klass, cycles = classes("threshold", SHORT_S, scenario=FASTEN_ONLY)
    assert not np.any(klass == COLLISION)
    check_the_classes_against_the_distances(klass, cycles)
    trust_the_commanded_pose(monkeypatch)
    klass, cycles = classes("threshold", SHORT_S, scenario=FASTEN_ONLY)
    assert np.count_nonzero(klass == COLLISION) > 0  # the park-then-dispatch contact of the issue
    check_the_classes_against_the_distances(klass, cycles)


def test_joint_work_runs_in_power_and_force_limiting():
    """fastest pairs operators and robots: their joint work runs at the hand-over points, in PFL (the cap
    logged), and nothing collides."""
    klass, cycles = classes("fastest", 600.0)
    in_pfl = np.isfinite(np.asarray(cycles["pfl_v_max"], float))
    assert in_pfl.any()
    assert np.allclose(np.asarray(cycles["pfl_v_max"], float)[in_pfl], 1.1927356724778186)  # lower arm, as in test_pfl
    assert np.all(np.asarray(cycles["pfl_speed"], float)[in_pfl] <= np.asarray(cycles["pfl_v_max"], float)[in_pfl])
    assert not np.any(klass == COLLISION)
    check_the_classes_against_the_distances(klass, cycles)


@pytest.mark.slow
@pytest.mark.parametrize("shield", ["", "+shield"])
@pytest.mark.parametrize("method", METHODS)
def test_an_hour_of_every_method_has_no_collision(method, shield):
    klass, cycles = classes(method + shield, 3600.0)
    assert not np.any(klass == COLLISION), np.asarray(cycles["t"])[klass == COLLISION][:5]
    check_the_classes_against_the_distances(klass, cycles)


def test_a_short_shift_of_the_shared_layout_has_no_collision():
    """The layout whose robots share the work: robot 1 does tasks at the stations it took over from robot 0
    (part_transfer's, station_2, or pick's, station_4), not only fasten's, and nothing collides."""
    ep = Episode(SHIFT, EpisodeOptions(method="threshold", seed=SEED, cycles=round(SHORT_S * 10)))
    log = ep.run()
    klass, cycles = np.asarray(log.columns["cycle_class"]), log.columns
    assert not np.any(klass == COLLISION), np.asarray(cycles["t"])[klass == COLLISION][:5]
    check_the_classes_against_the_distances(klass, cycles)
    done = log.task_rows
    by_robot1 = {t for t, a in zip(done["type"], done["agent_id"], strict=True) if a == "robot1"}
    assert by_robot1 & {"station_2", "station_4"}, by_robot1


@pytest.mark.slow
def test_an_hour_of_threshold_collides_when_the_interlock_trusts_commands(monkeypatch):
    trust_the_commanded_pose(monkeypatch)
    klass, _ = classes("threshold", 3600.0, scenario=FASTEN_ONLY)
    assert np.count_nonzero(klass == COLLISION) > 0
