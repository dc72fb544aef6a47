"""The fatigue shield: a human's bid is admissible only if the human's fatigue (the scalar the semaphore uses)
stays at or below ``threshold - margin`` at every instant of the bundle (the scenario's [shield] section, or
a method's ``+shield`` suffix).

The peak over a bundle is checked one of two ways:
- ``lookahead`` (any FMU): the FMUs themselves are stepped ahead at the communication step over the running
  task's remainder, the bundle and the rest after it for as long as the fatigue still rises (the after-work
  rise of the FMU at hand, at most ``tail_max_s``), and the largest value is taken
  (``HumanFatigue.predict_peaks``);
- ``certified`` (the project's 3CC-r only): the closed-form upper bound of ``fmus/bound_3ccr.py``, chained over
  the same plan, which is proven to lie above the model.
Either way the plan is the one the master will execute (the admission, :mod:`.admission`, makes it from the
floor): its loads change on whole communication steps, where the master changes them, and each task not yet
started takes the work time of a human at the limit itself (a human works more slowly when tired, and a
shielded human starts a task at or below the limit).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from fatigue_auction.twin.scenario import ScenarioError, require
from fatigue_auction.twin.spread import ParameterSpread

if TYPE_CHECKING:
    from fatigue_auction.allocators.round_builder import PlannedTask
    from fatigue_auction.twin.human import HumanFatigue

SUFFIX = "+shield"
MODES = ("lookahead", "certified")
MODELS = ("nominal", "conservative", "estimated")


@dataclass(frozen=True)
class ShieldConfig:
    enabled: bool
    threshold: float | Literal["red"]  # "red": the semaphore's red_min
    margin: float
    mode: Literal["lookahead", "certified"]
    tail_max_s: float  # the look-ahead's rest after a plan lasts while the fatigue rises, at most this long
    # The model the shield and the bids judge a human by, under a parameter spread (see model_multipliers).
    model: Literal["nominal", "conservative", "estimated"] = "nominal"
    # "conservative": the spread's quantile each parameter takes, on its worse side; "estimated": the quantile
    # of a plan's peak over the particle filter's particles that must stay under the limit
    quantile: float = 0.95

    def __post_init__(self) -> None:
        require(self.threshold == "red" or 0 < self.threshold <= 1, "threshold", 'must be in (0, 1] or "red"')
        require(self.margin >= 0, "margin", "must be >= 0")
        require(self.mode in MODES, "mode", f"must be one of {', '.join(MODES)}")
        require(0 < self.tail_max_s < math.inf, "tail_max_s", "must be a finite number of seconds > 0")
        require(self.model in MODELS, "model", f"must be one of {', '.join(MODELS)}")
        require(0.5 <= self.quantile < 1, "quantile", "must be in [0.5, 1): the worse side of the median")
        require(
            not (self.model == "estimated" and self.mode == "certified"),
            "model",
            "'estimated' checks a plan by its particles' look-ahead: use shield.mode = 'lookahead'",
        )

    def model_multipliers(self, spread: ParameterSpread, worse: Mapping[str, str]) -> dict[str, float]:
        """The multiplier of each spread parameter in the model: 1 (nominal), or (conservative) the spread's
        ``quantile`` where a higher value tires faster and its ``1 - quantile`` where a lower one does
        (``worse``: parameter -> "higher" or "lower")."""
        if self.model != "conservative":  # (the estimated shield's bids: the nominal model)
            return dict.fromkeys(worse, 1.0)
        high, low = spread.quantile(self.quantile), spread.quantile(1.0 - self.quantile)
        return {n: high if way == "higher" else low for n, way in worse.items()}

    def threshold_value(self, red_min: float) -> float:
        """The threshold every shielded episode must stay at or below."""
        return red_min if self.threshold == "red" else float(self.threshold)

    def limit(self, red_min: float) -> float:
        """The largest fatigue a shielded bundle may reach: ``threshold - margin``."""
        return self.threshold_value(red_min) - self.margin

    def check_limit(self, red_min: float, floor: float, what: str, source: str) -> None:
        """Refuse a limit at or below ``floor``, the fatigue a human starts at (``what`` names it; ``source`` is
        the scenario's file): for the project's FMUs an offset fatigue never falls below, so no human could
        ever be given work, and nothing else would say why."""
        limit = self.limit(red_min)
        if not limit > floor:
            raise ScenarioError(
                f"{source}: shield.threshold: the shield's limit threshold - margin = "
                f"{self.threshold_value(red_min):g} - {self.margin:g} = {limit:g} is at or below {what} = "
                f"{floor:g}: a fresh human is already at the limit, and the shield would refuse every human bid "
                "(raise shield.threshold or lower shield.margin)"
            )


def split_method(name: str) -> tuple[str, bool]:
    """A method name and whether it carries the shield suffix: ``"paper+shield"`` -> ``("paper", True)``."""
    if name.endswith(SUFFIX):
        return name[: -len(SUFFIX)], True
    return name, False


class Shield:
    """The peaks a shield checks, for one episode's humans: ``peaks(human, plans)`` per plan of (walk seconds,
    loads, work seconds) tasks (the running task's remainder first, if any); a plan is admissible when its peak
    is at most ``limit``."""

    def __init__(self, config: ShieldConfig, red_min: float, h: float) -> None:
        self.config, self.h = config, h
        self.limit = config.limit(red_min)
        self.threshold = config.threshold_value(red_min)
        self._params: dict[int, dict] = {}  # certified: per human (by id), its regions' 3CC-r parameters

    def peaks(self, human: HumanFatigue, plans: Sequence[Sequence[PlannedTask]]) -> list[float]:
        if self.config.mode == "lookahead":
            return human.predict_peaks(plans, self.h, self.config.tail_max_s)
        from fatigue_auction.fmus.bound_3ccr import human_bound, state_of

        params = self._parameters(human)
        states = {r: state_of(u) for r, u in human.units.items()}
        return [
            human_bound(states, params, [(walk, human.project(loads), work) for walk, loads, work in plan]).peak
            for plan in plans
        ]

    def _parameters(self, human: HumanFatigue) -> dict:
        params = self._params.get(id(human))
        if params is None:
            from fatigue_auction.fmus.bound_3ccr import parameters_of

            params = {}
            for region, unit in human.units.items():
                where = (
                    f"shield.mode = 'certified' needs the project's 3CC-r FMU (fmus/3ccr) in every region; "
                    f"{getattr(unit, 'path', region)}"
                )
                try:
                    params[region] = parameters_of(unit)
                    outputs = set(unit.outputs())
                except Exception as exc:  # a third-party FMU lacks the variables, or the unit cannot read them
                    raise ValueError(f"{where}: {exc}") from None
                if not {"MF", "MA"} <= outputs:
                    raise ValueError(f"{where} has no output MF or MA")
            self._params[id(human)] = params
        return params
