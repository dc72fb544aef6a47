"""The round builder keeps each bundle's geometric terms across structures (allocators/round_builder.py,
``RoundBuilder._terms``): a shift episode priced with them kept and one priced afresh every time write the same
rounds, bid for bid."""

import numpy as np
import pytest

from fatigue_auction.allocators.round_builder import RoundBuilder
from fatigue_auction.twin.master import Episode, EpisodeOptions
from fatigue_auction.twin.scenario import load_scenario


class Forgetful(dict):
    """A dict that keeps nothing: every bundle's terms computed afresh, as before they were kept."""

    def __setitem__(self, key, value) -> None:
        pass


def rounds(method: str, forget: bool, monkeypatch) -> tuple[dict, int]:
    if forget:
        init = RoundBuilder.__init__

        def forgetful_init(self, *args, **kwargs):
            init(self, *args, **kwargs)
            self._terms = Forgetful()

        monkeypatch.setattr(RoundBuilder, "__init__", forgetful_init)
    scenario = load_scenario("shift").with_overrides({"workflow.demand": 1.5})
    ep = Episode(scenario, EpisodeOptions(method=method, seed=5, cycles=1500, oracle="off"))
    ep.run()
    kept = 0 if forget else len(ep.allocation._rounds._terms)
    monkeypatch.undo()
    return ep.log.rounds, kept


@pytest.mark.parametrize("method", ["paper", "paper+shield"])
def test_kept_terms_price_the_same_rounds(method, monkeypatch):
    fresh, _ = rounds(method, True, monkeypatch)
    kept, n_kept = rounds(method, False, monkeypatch)
    assert n_kept > 0  # terms were kept (and, below, reused by later structures)
    assert len(kept["cycle"]) == len(fresh["cycle"]) > 20
    for column in ("cycle", "task_ids", "n_bids", "welfare"):
        assert kept[column] == fresh[column], column
    for column in ("bid_agent", "bid_ptr", "bid_tasks", "bid_values", "bid_durations", "capacities", "bid_partner"):
        for a, b in zip(kept[column], fresh[column], strict=True):
            assert np.array_equal(a, b), column
