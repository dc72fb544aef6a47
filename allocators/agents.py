"""The kinds of agent that bid in the auction, one name for each (the twin's agents carry them too)."""

from __future__ import annotations

from enum import StrEnum

__all__ = ["JOINT", "AgentKind", "agent_id", "kind_of"]

# The collaborative mode: a human and a robot on one task (a joint bid names both; result tables say "joint").
JOINT = "joint"


class AgentKind(StrEnum):
    """A human or a robot. A ``str``: its value is what result tables hold ("human", "robot")."""

    HUMAN = "human"
    ROBOT = "robot"


def agent_id(kind: AgentKind, slot: int) -> str:
    """An agent's id in logs and tables: its kind and its place among the agents of that kind ("human0")."""
    return f"{kind.value}{slot}"


def kind_of(agent_id: str) -> AgentKind:
    """The kind of the agent with id ``agent_id`` (the inverse of :func:`agent_id`)."""
    for kind in AgentKind:
        if agent_id.startswith(kind.value) and agent_id[len(kind.value) :].isdigit():
            return kind
    raise ValueError(f"{agent_id!r} is not an agent id (a kind followed by a number, e.g. 'human0')")
