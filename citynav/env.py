"""The UAV: its state, CityNav's discrete actions, a step budget and the recorded trajectory.

Actions as in CityNav: STOP; MOVE_FORWARD 5 m along the heading; TURN_LEFT / TURN_RIGHT by 30 degrees (yaw is
counter-clockwise from +x, so left adds); GO_UP / GO_DOWN 2 m. There is no simulator: CityNav's views are
crops of the orthophoto, which is what ``citynav.render`` draws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

from .geometry import Pose, wrap_angle

FORWARD_M = 5.0
TURN_RAD = math.pi / 6
CLIMB_M = 2.0


class Action(IntEnum):
    STOP = 0
    MOVE_FORWARD = 1
    TURN_LEFT = 2
    TURN_RIGHT = 3
    GO_UP = 4
    GO_DOWN = 5


def apply_action(pose: Pose, action: Action) -> Pose:
    """The pose after one action."""
    if action == Action.MOVE_FORWARD:
        return Pose(
            pose.x_m + FORWARD_M * math.cos(pose.yaw_rad),
            pose.y_m + FORWARD_M * math.sin(pose.yaw_rad),
            pose.z_m,
            pose.yaw_rad,
        )
    if action == Action.TURN_LEFT:
        return Pose(pose.x_m, pose.y_m, pose.z_m, wrap_angle(pose.yaw_rad + TURN_RAD))
    if action == Action.TURN_RIGHT:
        return Pose(pose.x_m, pose.y_m, pose.z_m, wrap_angle(pose.yaw_rad - TURN_RAD))
    if action == Action.GO_UP:
        return Pose(pose.x_m, pose.y_m, pose.z_m + CLIMB_M, pose.yaw_rad)
    if action == Action.GO_DOWN:
        return Pose(pose.x_m, pose.y_m, pose.z_m - CLIMB_M, pose.yaw_rad)
    return pose


@dataclass
class UAVEnv:
    """A UAV flying from ``start`` with at most ``max_actions`` actions; every pose is recorded.

    Args:
        start (`Pose`): Start pose.
        max_actions (`int`, defaults to 150): Action budget of the episode (FlightGPT: 2 queries x 75).
    """

    start: Pose
    max_actions: int = 150
    trajectory: list[Pose] = field(default_factory=list)
    actions: list[Action] = field(default_factory=list)
    stopped: bool = False

    def __post_init__(self):
        if self.max_actions < 0:
            raise ValueError(f"max_actions must be >= 0, got {self.max_actions}.")
        if not self.trajectory:
            self.trajectory.append(self.start)

    @property
    def pose(self) -> Pose:
        return self.trajectory[-1]

    @property
    def budget_left(self) -> int:
        return self.max_actions - len(self.actions)

    @property
    def done(self) -> bool:
        return self.stopped or self.budget_left <= 0

    def step(self, action: Action) -> Pose:
        """Apply one action (ignored once done); STOP ends the episode."""
        if self.done:
            return self.pose
        action = Action(action)
        self.actions.append(action)
        if action == Action.STOP:
            self.stopped = True
            return self.pose
        self.trajectory.append(apply_action(self.pose, action))
        return self.pose
