"""Power and force limiting (ISO/TS 15066 Annex A, now ISO 10218-2:2025 Annex A) for joint work.

Pure functions of the ``[pfl]`` section (:class:`PflParams`): the robot's effective mass (A.4), the reduced
mass of a contact (A.3) and the transient-contact speed limit of a body region (A.5),

    v_max = F_T / sqrt(mu k),   mu = (1/m_H + 1/m_R)^-1,   m_R = M/2 + m_L,   F_T = 2 F_QS,

with M the robot's moving mass, m_L its payload and tool, and per body region m_H its effective mass, k its
spring constant and F_QS its quasi-static force limit (Table A.2; transient contact allows twice that, the
head and face excluded). Which regions the robot can reach at a joint station (those within ``workspace_m``
of its hand-over point) the cell measures (:meth:`~fatigue_auction.twin.cell.Cell.pfl_limit`); the speed cap
is the lowest v_max among them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from fatigue_auction.twin.scenario import Scenario, load_scenario, require


@dataclass(frozen=True)
class BodyRegion:
    """One ISO/TS 15066 body region: its effective mass (kg), spring constant (N/mm), the permissible
    quasi-static contact force (N) and whether transient contact (twice that force) is allowed there."""

    effective_mass_kg: float
    spring_constant_n_per_mm: float
    quasi_static_force_n: float
    transient: bool

    def __post_init__(self) -> None:
        for name in ("effective_mass_kg", "spring_constant_n_per_mm", "quasi_static_force_n"):
            require(getattr(self, name) > 0, name, "must be > 0")


@dataclass(frozen=True)
class PflParams:
    """The ``[pfl]`` section: the robot's masses and reach, and the body regions' Annex A data."""

    moving_mass_kg: float
    payload_kg: float
    tool_mass_kg: float
    workspace_m: float
    regions: dict[str, BodyRegion] = field(default_factory=dict)

    def __post_init__(self) -> None:
        require(self.moving_mass_kg > 0, "moving_mass_kg", "must be > 0")
        require(self.payload_kg >= 0, "payload_kg", "must be >= 0")
        require(self.tool_mass_kg >= 0, "tool_mass_kg", "must be >= 0")
        require(self.workspace_m > 0, "workspace_m", "must be > 0")
        require(bool(self.regions), "regions", "needs at least one body region")

    @classmethod
    def from_scenario(cls, scenario: Scenario | None = None) -> PflParams:
        return (scenario or load_scenario()).section("pfl", cls)

    def region(self, name: str) -> BodyRegion:
        try:
            return self.regions[name]
        except KeyError:
            known = ", ".join(self.regions)
            raise KeyError(f"pfl.regions has no body region '{name}' (known: {known})") from None


def robot_effective_mass(p: PflParams) -> float:
    """m_R = M/2 + m_L (A.4): half the moving mass, plus the payload and the tool."""
    return p.moving_mass_kg / 2 + p.payload_kg + p.tool_mass_kg


def reduced_mass(m_h: float, m_r: float) -> float:
    """mu = (1/m_H + 1/m_R)^-1 (A.3)."""
    return 1.0 / (1.0 / m_h + 1.0 / m_r)


def transient_speed_limit(region: str, p: PflParams) -> float:
    """v_max = F_T / sqrt(mu k) (A.5) for transient contact with ``region``, F_T = 2 F_QS; 0 for a region
    where transient contact is not allowed (the head, the face): the robot must not move where it can reach
    them."""
    r = p.region(region)
    if not r.transient:
        return 0.0
    mu = reduced_mass(r.effective_mass_kg, robot_effective_mass(p))
    return 2.0 * r.quasi_static_force_n / math.sqrt(mu * r.spring_constant_n_per_mm * 1000.0)


def speed_cap(regions: Iterable[str], p: PflParams) -> tuple[float, str]:
    """The PFL speed cap where the robot can reach ``regions``: the lowest v_max among them, with its region.
    ValueError for no region (a joint station where the robot reaches no one needs no cap: a layout error)."""
    limits = sorted((transient_speed_limit(name, p), name) for name in set(regions))
    if not limits:
        raise ValueError("no body region within the robot's reach: the joint station shares no workspace")
    return limits[0]
