"""The cell as a Gymnasium environment (``pip install 'fatigue-auction[gym]'``): one auction round of a real
episode after another, decided bid by bid by a learner, with the oracle's optimum of every round in ``info``.

Importing this package registers :data:`ENV_ID`: ``gymnasium.make("fatigue_auction/Cell-v0", ...)`` takes the
keyword arguments of :class:`~fatigue_auction.gym.env.CellEnv`.
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as exc:  # an optional extra: say how to get it
    raise ImportError("fatigue_auction.gym needs gymnasium: pip install 'fatigue-auction[gym]'") from exc

from fatigue_auction.gym.env import CellEnv
from fatigue_auction.gym.policies import paper_policy, random_policy, run_policy

ENV_ID = "fatigue_auction/Cell-v0"

__all__ = ["ENV_ID", "CellEnv", "paper_policy", "random_policy", "run_policy"]

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="fatigue_auction.gym.env:CellEnv")
