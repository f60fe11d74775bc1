"""CityNav's look-ahead teacher over an episode's human trajectory: how many actions it takes, as the released
episode generator counts them for its 500-action filter.

The released code (CityNav's ``generate_episodes_from_mturk_trajectories``, which FlightGPT's evaluation loads)
fixes every recorded position at the map's ground level + 50 m, extends the trajectory with the last marker,
interpolates it every 5 m (``straight_line_trajectory`` per segment, a point kept when it lies more than 5 m from
the last kept one), then simulates the look-ahead teacher from the start pose with a look-ahead of one waypoint:
STOP within 5 m of the path's end, GO_UP / GO_DOWN beyond 1 m of height, TURN_LEFT / TURN_RIGHT beyond 30
degrees of heading, else MOVE_FORWARD; after each move the path is cut to its waypoint nearest the UAV (no
looking back). The episode is kept when the actions, the final STOP included, number at most 500.

This counts what that filter reads; ``citynav.planner`` is the closed loop's planner towards a predicted goal.
"""

from __future__ import annotations

import math

import numpy as np

from .env import Action, apply_action
from .geometry import Pose, wrap_angle

INTERPOLATION_STRIDE_M = 5.0
STOP_DISTANCE_M = 5.0
VERTICAL_THRESHOLD_M = 1.0
TURN_THRESHOLD_RAD = math.pi / 6
LOOKAHEAD_WAYPOINTS = 1  # the generator's LookaheadTeacherParams(lookahead=1)


def straight_line(src, dst, stride_m: float = INTERPOLATION_STRIDE_M) -> list[np.ndarray]:
    """Points from ``src`` towards ``dst`` every ``stride_m`` (the released ``straight_line_trajectory``: the
    stride is divided by ``distance + 0.01``, and ``dst`` itself ends the list)."""
    src, dst = np.asarray(src, dtype=np.float64), np.asarray(dst, dtype=np.float64)
    distance = float(np.linalg.norm(dst - src))
    stride = (dst - src) / (distance + 0.01) * stride_m
    return [src + i * stride for i in range(int(distance / stride_m))] + [dst]


def interpolated_path(points) -> np.ndarray:
    """The released ``interpolated_trajectory``: the first point, then each segment's straight-line points that lie
    more than the stride from the last point kept."""
    path = [np.asarray(points[0], dtype=np.float64)]
    for src, dst in zip(points[:-1], points[1:]):
        for point in straight_line(src, dst):
            if float(np.linalg.norm(path[-1] - point)) > INTERPOLATION_STRIDE_M:
                path.append(point)
    return np.array(path)


def teacher_action(pose: Pose, path: np.ndarray) -> Action:
    """The look-ahead teacher's action at ``pose`` along ``path`` (waypoints, metres)."""
    here = np.array([pose.x_m, pose.y_m, pose.z_m])
    if float(np.linalg.norm(path[-1] - here)) < STOP_DISTANCE_M:
        return Action.STOP
    nearest = int(np.argmin(np.linalg.norm(path - here, axis=1)))
    waypoint = path[min(nearest + LOOKAHEAD_WAYPOINTS, len(path) - 1)]
    dx, dy, dz = waypoint - here
    if dz > VERTICAL_THRESHOLD_M:
        return Action.GO_UP
    if dz < -VERTICAL_THRESHOLD_M:
        return Action.GO_DOWN
    turn = 0.0 if math.hypot(dx, dy) < 0.01 else wrap_angle(math.atan2(dy, dx) - pose.yaw_rad)
    if turn > TURN_THRESHOLD_RAD:
        return Action.TURN_LEFT
    if turn < -TURN_THRESHOLD_RAD:
        return Action.TURN_RIGHT
    return Action.MOVE_FORWARD


def teacher_action_count(start: Pose, positions_m, altitude_m: float, limit: int) -> int:
    """Actions (the final STOP included) the teacher takes from ``start`` along ``positions_m`` (the recorded
    positions and the last marker), every height fixed at ``altitude_m``; counting stops past ``limit`` (the
    filter's bound, which also bounds a path the teacher never finishes)."""
    points = [(float(x), float(y), altitude_m) for x, y, _ in positions_m]
    path = interpolated_path(points)
    pose = Pose(start.x_m, start.y_m, altitude_m, start.yaw_rad)
    actions = 0
    while actions <= limit:
        action = teacher_action(pose, path)
        actions += 1
        if action == Action.STOP:
            return actions
        pose = apply_action(pose, action)
        here = np.array([pose.x_m, pose.y_m, pose.z_m])
        path = path[int(np.argmin(np.linalg.norm(path - here, axis=1))) :]
    return actions
