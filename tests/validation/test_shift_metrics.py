"""The shift's summary metrics and the per-human fatigue columns they are computed from."""

from __future__ import annotations

import numpy as np
import pytest

from fatigue_auction.twin.master import Episode, EpisodeOptions
from fatigue_auction.twin.scenario import load_scenario
from fatigue_auction.validation.analysis.metrics import jain_index, limit_metrics, shift_metrics
from fatigue_auction.validation.campaign.episode import episode_output

KEY = bytes(range(32))


def test_jain_index_by_hand():
    assert jain_index(np.array([0.3, 0.3, 0.3])) == pytest.approx(1.0)
    assert jain_index(np.array([1.0, 0.0, 0.0])) == pytest.approx(1 / 3)
    assert jain_index(np.array([0.2, 0.4])) == pytest.approx(0.36 / 0.4)


def test_shift_metrics_by_hand():
    cycles = {
        "fatigue": np.array([0.1, 0.5, 0.3]),
        "semaphore": np.array([0, 2, 1]),
        "pending": np.array([0, 2, 4]),
        "human1_fatigue": np.array([0.3, 0.5, 0.1]),
        "human0_fatigue": np.array([0.1, 0.2, 0.3]),
    }
    tasks = {"agent_id": ["human0", "robot0", "human0"], "start_t": [0.0, 0.5, 1.0], "done_t": [0.2, 1.5, 1.2]}
    m = shift_metrics(cycles, tasks, h=1.0)
    assert m["peak_fatigue"] == 0.5
    assert m["pct_time_above_red"] == pytest.approx(100 / 3)
    assert m["jain_fatigue"] == pytest.approx(0.5**2 / (2 * (0.2**2 + 0.3**2)))  # means 0.2 and 0.3
    assert m["mean_queue"] == 2.0
    assert m["busy_pct_human0"] == pytest.approx(100 * 0.4 / 3) and m["busy_pct_robot0"] == pytest.approx(100 / 3)
    one = shift_metrics({**{k: cycles[k] for k in ("fatigue", "semaphore", "pending")}}, tasks, h=1.0)
    assert one["jain_fatigue"] == 1.0  # one human is treated alike with itself


def test_limit_metrics_by_hand():
    fatigue = np.array([0.2, 0.26, 0.2600189, 0.25], dtype=np.float32)
    m = limit_metrics({"fatigue": fatigue}, 0.26)
    assert m == {"shield_limit": 0.26, "limit_violation": 1, "time_above_limit_pct": 25.0}
    # at the limit is not above it, also in the stored float32 (the limit compared in the same precision)
    assert limit_metrics({"fatigue": fatigue[:2]}, 0.26)["limit_violation"] == 0
    assert limit_metrics({"fatigue": np.array([np.float32(0.26)])}, 0.26)["limit_violation"] == 0


@pytest.mark.parametrize("detail", ["full", "semaphore"])
def test_each_humans_fatigue_is_logged_in_a_cell_of_several(detail):
    scenario = load_scenario("cell_2x2").with_overrides({"privacy.fatigue_detail": detail})
    ep = Episode(scenario, EpisodeOptions(cycles=600, cadence="event", oracle="off"))
    out = episode_output(ep.run(), ep.h, scenario, KEY)
    cycles = out.tables["cycles"].to_pandas()
    if detail == "semaphore":
        assert not [c for c in cycles if "fatigue" in c]
        return
    each = cycles[["human0_fatigue", "human1_fatigue"]].to_numpy()
    assert (cycles["fatigue"].to_numpy() == each.max(axis=1)).all()  # the most tired human's
    assert each.std(axis=0).min() > 0 and (each[:, 0] != each[:, 1]).any()
    means = each.astype(float).mean(axis=0)
    assert out.summary["jain_fatigue"] == pytest.approx(means.sum() ** 2 / (2 * (means**2).sum()))
    assert out.summary["peak_fatigue"] == pytest.approx(float(cycles["fatigue"].max()))
    limit = out.summary["shield_limit"]
    assert limit == pytest.approx(0.39)  # the default: red 0.40 - 0.01, whether shielded or not
    above = cycles["fatigue"].to_numpy() > np.float32(limit)
    assert out.summary["limit_violation"] == int(above.any())
    assert out.summary["time_above_limit_pct"] == pytest.approx(100.0 * above.mean())
