"""The agents' bodies as the simulator shows them: each robot and human posed only where it differs.

The scene may hold an intermediate sub-step's poses (the separation monitor measures earlier instants, a
snapshot poses human 0 at work); what it shows is remembered per body so that only what differs is reset.
"""

from __future__ import annotations

import numpy as np

from fatigue_auction.twin.human_body import HumanAvatar, Posture
from fatigue_auction.twin.robot import Robot


class Scene:
    """The robots' and humans' bodies in the simulator, and what each one shows now."""

    def __init__(self, robots: list[Robot], avatars: list[HumanAvatar]) -> None:
        self.robots, self.avatars = robots, avatars
        # Body name -> the joint vector (a robot's) or the posture (a human's) last put in the scene.
        self._shown_q: dict[str, np.ndarray] = {}
        self._shown_posture: dict[str, Posture] = {}

    def show_robot(self, i: int, q: np.ndarray) -> None:
        robot = self.robots[i]
        if self._shown_q.get(robot.name) is not q:
            robot.set_configuration(q)
            self._shown_q[robot.name] = q

    def show_human(self, j: int, posture: Posture) -> None:
        o = self.avatars[j]
        shown = self._shown_posture.get(o.name)
        if shown is not posture and shown != posture:
            o.apply(posture, shown)
            self._shown_posture[o.name] = posture

    def forget(self, name: str | None = None) -> None:
        """The body ``name`` (None: every body) was posed behind the scene's back: pose it afresh next time."""
        if name is None:
            self._shown_q.clear()
            self._shown_posture.clear()
        else:
            self._shown_q.pop(name, None)
            self._shown_posture.pop(name, None)
