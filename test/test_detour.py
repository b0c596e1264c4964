"""The detour term of the standoff nominal velocity (ROS-free, no timings)."""

import numpy as np

from lttconvoy_ros.core.params import ConvoyParams
from lttconvoy_ros.core.qp.detour import detoured_nominal
from lttconvoy_ros.core.qp.rows import BodyOffsets, build_rows
from lttconvoy_ros.core.qp.surroundings import Surroundings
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
                      Surroundings.one(2), (2.0, 1.0), body)
    return detoured_nominal(rows, position[None, :], TARGET, nominal[None, :], np.zeros((1, 2)),
                            2.0, PARAMS.collision_radius, 0.5 * PARAMS.input_limit)[0][0]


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
        # Engaged in full: the nominal is replaced by the way along the wall,
        # not kept; round its near (west) end, the shorter way to a target
        # more north than east of it.
        assert out @ np.array([-1.0, 1.0]) > 0.0 and np.linalg.norm(out - nominal) > 0.5
    # The same way round on both sides of the switch (no reversal).
    cosine = outputs[0] @ outputs[1] / (np.linalg.norm(outputs[0]) * np.linalg.norm(outputs[1]))
    assert cosine > 0.8


def _step(params: ConvoyParams, position, wrecks, target, v_hat, obstacles=(), fleet_size=8,
          centroid=None) -> np.ndarray:
    """One robot's QP answer (u, m/s) beside standing wrecks (no moving
    neighbours); ``centroid``: the working fleet's (default the robot's own)."""
    from lttconvoy_ros.core.qp import FleetController
    controller = FleetController(params, obstacles, fleet_size=fleet_size, body_offset=LOOKAHEAD_M)
    wrecks = np.asarray(wrecks, float).reshape(-1, 2)
    kinds = np.full((1, len(wrecks)), NeighbourKind.STANDING, dtype=np.int8)
    body = BodyOffsets(np.array([LOOKAHEAD_M]), np.full(len(wrecks), LOOKAHEAD_M))
    result = controller.step(np.array([position], float), wrecks, kinds, np.asarray(target, float),
                             np.array([v_hat], float), centroid=np.array([position if centroid is None else centroid],
                                                                         float), body=body,
                             other_velocities=np.zeros_like(wrecks))
    return result.u[0]


def test_a_robot_in_the_notch_between_two_wrecks_leaves_it():
    # Two wrecks too close to pass between, the robot touching both in the
    # notch on the side away from the target. The way round the wall leads
    # away from the target for a while: with the target row's demand to
    # approach straight on (slack) the QP's answer was u = 0, for good.
    params = ConvoyParams(formulation='standoff', collision_radius=1.135, sensing_radius=4.035)
    wrecks = [[-1.921, -1.628], [0.327, -0.066]]
    # The rest of the fleet is round the target, far off: the centroid a few
    # centimetres from it.
    target = np.array([-20.0, 13.0])
    u = _step(params, [-0.400, -1.418], wrecks, target, [-0.046, 0.030], centroid=target + [0.085, -0.062])
    assert np.linalg.norm(u) > 0.05
    away = [(np.array([-0.400, -1.418]) - wreck) / np.linalg.norm(np.array([-0.400, -1.418]) - wreck)
            for wreck in wrecks]
    assert u @ (away[0] + away[1]) > 0.05      # out of the notch


def test_a_robot_in_a_narrow_gap_keeps_one_way_through_it():
    # A gap between two wrecks 13 cm wider than the robot needs: the way
    # along the nearer one heads slightly into the other. A strict test of
    # that flipped the tangent with millimetres of motion and the robot
    # chattered in the gap for minutes.
    params = ConvoyParams(formulation='standoff', collision_radius=1.464, sensing_radius=4.364)
    wrecks = [[0.078, 1.032], [-1.761, -2.359], [0.137, -2.857]]
    kinds = np.full((1, 3), NeighbourKind.STANDING, dtype=np.int8)
    body = BodyOffsets(np.array([LOOKAHEAD_M]), np.full(3, LOOKAHEAD_M))
    target, nominal = np.array([-6.4, -11.3]), np.array([-0.19, -0.38])
    outputs = []
    for position in ([-0.731, -0.804], [-0.737, -0.800], [-0.734, -0.802]):
        position = np.array([position])
        rows = build_rows(params, position, np.array(wrecks), kinds, target, np.zeros((1, 2)),
                          Surroundings.one(2), (2.5, 1.25), body)
        outputs.append(detoured_nominal(rows, position, target, nominal[None, :], np.zeros((1, 2)), 2.5,
                                        params.collision_radius, 0.5 * params.input_limit)[0][0])
    for a in outputs[1:]:
        assert a @ outputs[0] / (np.linalg.norm(a) * np.linalg.norm(outputs[0])) > 0.8

