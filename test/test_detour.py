"""The detour term of the standoff nominal velocity (ROS-free, no timings)."""

import numpy as np

from lttconvoy_ros.core.params import ConvoyParams
from lttconvoy_ros.core.qp.detour import detoured_nominal
from lttconvoy_ros.core.qp.rows import BodyOffsets, build_rows
from lttconvoy_ros.core.vocabulary import NeighbourKind

LOOKAHEAD_M = 0.2
PARAMS = ConvoyParams(formulation='standoff', collision_radius=1.73, sensing_radius=4.63)
# Two wrecks too close together to pass between (one wall), the target far
# beyond them: a robot at the wall's south-west end, its way to the target
# running into the nearer wreck.
WRECKS = np.array([[7.654, 7.059], [9.784, 6.762]])
TARGET = np.array([24.7, 30.2])


def _detoured(position: np.ndarray, nominal: np.ndarray) -> np.ndarray:
    kinds = np.full((1, 2), NeighbourKind.STANDING, dtype=np.int8)
    body = BodyOffsets(np.array([LOOKAHEAD_M]), np.full(2, LOOKAHEAD_M))
    rows = build_rows(PARAMS, position[None, :], WRECKS, kinds, TARGET, np.zeros((1, 2)),
                      np.zeros((0, 2)), np.zeros(0), (2.0, 1.0), body)
    return detoured_nominal(rows, position[None, :], TARGET, nominal[None, :], np.zeros((1, 2)),
                            2.0, PARAMS.collision_radius, 0.5 * PARAMS.input_limit)[0]


def test_detour_holds_on_as_the_far_end_of_a_wall_comes_into_reach():
    # Between these two points (3.5 cm apart) the farther wreck comes within
    # reach (barrier < r), and the followed tangent turns onto it. The robot
    # is still at the nearer wreck: the detour must not let go (it did, and
    # the robot chattered on the spot for minutes, the QP sliding it back the
    # other way each time).
    nominal = np.array([0.39, 0.55])                      # the pull towards the target
    before, after = np.array([6.100, 5.570]), np.array([6.125, 5.545])
    reach = PARAMS.collision_radius + 2 * LOOKAHEAD_M
    far = [float(np.linalg.norm(p - WRECKS[1])) - reach for p in (before, after)]
    assert far[0] > PARAMS.collision_radius > far[1]
    outputs = [_detoured(p, nominal) for p in (before, after)]
    for out in outputs:
        # Engaged in full: the nominal is replaced by the way along the wall
        # (south-east, round the wall's far end), not kept.
        assert out @ np.array([1.0, -1.0]) > 0.0 and np.linalg.norm(out - nominal) > 0.5
    # The same way round on both sides of the switch (no reversal).
    cosine = outputs[0] @ outputs[1] / (np.linalg.norm(outputs[0]) * np.linalg.norm(outputs[1]))
    assert cosine > 0.8
