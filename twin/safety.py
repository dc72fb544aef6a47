"""Speed and separation monitoring (ISO/TS 15066, ISO 13855 speeds) and the per-cycle safety verdict.

Pure functions of the ``[safety]`` section (:class:`SafetyParams`): the protective separation distance, the
stop and slow-down distances (a tired human's semaphore widens the band), the speed scale a separation
allows, and the cycle's verdict. The separations themselves are measured by the distance monitor
(:mod:`.distance`).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

from fatigue_auction.twin.cycle_class import SEVERITY, CycleClass
from fatigue_auction.twin.scenario import Scenario, load_scenario, require
from fatigue_auction.twin.semaphore import COLOURS as SEMAPHORE  # the colour names the cell accepts


@dataclass(frozen=True)
class SafetyParams:
    """The ``[safety]`` section."""

    monitoring: bool
    reaction_time_s: float
    stop_speeds: list[float]
    stop_times_s: list[float]
    stop_distances_m: list[float]
    intrusion_m: float
    human_uncertainty_m: float
    robot_uncertainty_m: float
    human_speed: float
    human_speed_close: float
    close_range_m: float
    exclusion_zone_m: float
    slowdown_band_m: float
    orange_widening_m: float
    red_widening_m: float
    substeps: int

    def __post_init__(self) -> None:
        for name in ("reaction_time_s", "human_speed", "human_speed_close", "slowdown_band_m"):
            require(getattr(self, name) > 0, name, "must be > 0")
        n = len(self.stop_speeds)
        require(n >= 2, "stop_speeds", "needs at least two points")
        require(self.stop_speeds[0] == 0.0, "stop_speeds", "must start at 0 (the robot at rest)")
        require(all(b > a for a, b in pairwise(self.stop_speeds)), "stop_speeds", "must increase strictly")
        for name in ("stop_times_s", "stop_distances_m"):
            values = getattr(self, name)
            require(len(values) == n, name, f"must have one value per stop_speeds entry ({n})")
            require(
                min(values) >= 0 and all(b >= a for a, b in pairwise(values)),
                name,
                "must be >= 0 and non-decreasing with speed",
            )
        for name in (
            "intrusion_m",
            "human_uncertainty_m",
            "robot_uncertainty_m",
            "close_range_m",
            "exclusion_zone_m",
            "orange_widening_m",
            "red_widening_m",
        ):
            require(getattr(self, name) >= 0, name, "must be >= 0")
        require(
            self.red_widening_m >= self.orange_widening_m,
            "red_widening_m",
            "must be >= orange_widening_m (a redder semaphore never narrows the band)",
        )
        require(1 <= self.substeps <= 100, "substeps", f"must be in 1..100, got {self.substeps}")

    @classmethod
    def from_scenario(cls, scenario: Scenario | None = None) -> SafetyParams:
        return (scenario or load_scenario()).section("safety", cls)


def stopping(robot_speed: float, p: SafetyParams) -> tuple[float, float]:
    """(T_s, B) at ``robot_speed`` from the stop-data table: piecewise linear in the speed, the last segment
    extended beyond the table (a faster robot never stops sooner)."""
    speeds = p.stop_speeds
    i = 1
    while i < len(speeds) - 1 and robot_speed > speeds[i]:
        i += 1
    w = (robot_speed - speeds[i - 1]) / (speeds[i] - speeds[i - 1])  # (both columns share the segment)
    times, distances = p.stop_times_s, p.stop_distances_m
    return (times[i - 1] + (times[i] - times[i - 1]) * w, distances[i - 1] + (distances[i] - distances[i - 1]) * w)


def protective_distance(robot_speed: float, p: SafetyParams) -> float:
    """ISO/TS 15066 S_p = v_h (T_r + T_s) + v_r T_r + B + C + Z_d + Z_r, with T_s and B at ``robot_speed``.

    v_h follows ISO 13855: the close-approach speed (2.0 m/s) if that gives at most ``close_range_m``
    (0.5 m), otherwise the walking speed (1.6 m/s) with the result not below ``close_range_m``.
    """
    t_s, b = stopping(robot_speed, p)
    fixed = robot_speed * p.reaction_time_s + b + p.intrusion_m + p.human_uncertainty_m + p.robot_uncertainty_m
    t = p.reaction_time_s + t_s
    close = p.human_speed_close * t + fixed
    if close <= p.close_range_m:
        return close
    return max(p.human_speed * t + fixed, p.close_range_m)


def stop_distance(robot_speed: float, p: SafetyParams) -> float:
    """Separation below which the robot must be stopped: S_p or the study's fixed zone, whichever is larger."""
    return max(protective_distance(robot_speed, p), p.exclusion_zone_m)


def slowdown_distance(stop: float, semaphore: str, p: SafetyParams) -> float:
    """Where slowing starts; a tired human (orange, red semaphore) gets a wider band."""
    if semaphore == "green":
        widening = 0.0
    elif semaphore == "orange":
        widening = p.orange_widening_m
    elif semaphore == "red":
        widening = p.red_widening_m
    else:
        raise ValueError(f"semaphore must be one of {', '.join(SEMAPHORE)}, got {semaphore!r}")
    return stop + p.slowdown_band_m + widening


def ramp(distance: float, stop: float, slowdown: float) -> float:
    """1 beyond the slow-down distance, 0 at or inside the stop distance, linear in between."""
    if distance >= slowdown:
        return 1.0
    if distance <= stop:
        return 0.0
    return (distance - stop) / (slowdown - stop)


def speed_scale(distance: float, robot_speed: float, semaphore: str, p: SafetyParams) -> float:
    """The largest speed factor s in [0, 1] the separation allows, S_p taken at the slowed speed.

    A slower robot has a smaller S_p (v_r T_r, and shorter stops), so s solves s = ramp(d; stop(s v_r), slow(s v_r));
    the right-hand side falls as s grows, so the fixed point is unique.
    """

    def allowed(s: float) -> float:
        stop = stop_distance(s * robot_speed, p)
        return ramp(distance, stop, slowdown_distance(stop, semaphore, p))

    at_full = allowed(1.0)
    if at_full >= 1.0:
        return 1.0
    at_rest = allowed(0.0)
    if at_rest <= 0.0:
        return 0.0
    if robot_speed <= 0.0:
        return at_rest  # S_p does not depend on s
    # g(s) = allowed(s) - s falls from > 0 to < 0 and is piecewise linear. Bracket the root between the
    # kinks of the stop-data table, then regula falsi (Illinois) finds it exactly within a linear piece.
    lo, hi = 0.0, 1.0
    g_lo, g_hi = at_rest - lo, at_full - hi
    for u in p.stop_speeds[1:]:
        s = u / robot_speed
        if s >= 1.0:
            break
        g = allowed(s) - s
        if g > 0:
            lo, g_lo = s, g
        else:
            hi, g_hi = s, g
            break
    side = 0
    for _ in range(60):
        s = lo + (hi - lo) * g_lo / (g_lo - g_hi)
        g = allowed(s) - s
        if abs(g) <= 1e-12 or hi - lo <= 1e-12:
            return s
        if g > 0:
            lo, g_lo = s, g
            if side == 1:
                g_hi *= 0.5
            side = 1
        else:
            hi, g_hi = s, g
            if side == -1:
                g_lo *= 0.5
            side = -1
    return lo


def classify(contact: bool, min_distance: float, stop: float, robot_moved: bool, throttled: bool) -> CycleClass:
    """The verdict of one cycle, most severe first."""
    if contact:
        return "collision"
    if robot_moved and min_distance < stop:
        return "separation_violation"
    if throttled:
        return "throttled"
    return "safe"


def classify_pfl(ssm: CycleClass, partner_contact: bool, speed: float, v_max: float) -> CycleClass:
    """The verdict of a robot in power and force limiting with its joint task's partner: ``ssm`` its verdict
    against the other humans (speed and separation monitoring), and the partner's contact intended if the
    robot's speed bound was at or below the cap ``v_max``, a collision above it; the more severe of the two."""
    if not partner_contact:
        return ssm
    pfl: CycleClass = "intended_contact" if speed <= v_max else "collision"
    return min(ssm, pfl, key=SEVERITY.index)
