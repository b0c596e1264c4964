"""Which way round a wall a detouring robot goes, and giving way (ROS-free, no timings)."""

import numpy as np

from lttconvoy_ros.core.params import ConvoyParams
from lttconvoy_ros.core.qp.detour import detoured_nominal
from lttconvoy_ros.core.qp.liveness import DEFAULT
from lttconvoy_ros.core.qp.rows import BodyOffsets, build_rows
from lttconvoy_ros.core.qp.surroundings import Surroundings
from lttconvoy_ros.core.qp.way_round import DetourMemory, Followed
from lttconvoy_ros.core.vocabulary import NeighbourKind

LOOKAHEAD_M = 0.2
# Two robots below the gap between two wrecks, each hugging its wreck and
# going round it towards the gap, touching each other: only one fits in
# the gap at a time, and the target is far beyond it.
PARAMS = ConvoyParams(formulation='standoff', collision_radius=1.983, sensing_radius=4.883)
ROBOTS = np.array([[-0.876, 2.194], [1.503, 1.991]])
WRECKS = np.array([[3.619, 3.087], [-1.619, 4.458]])
TARGET = np.array([1.7, 19.5])
V_HAT = np.array([0.008, 0.097])
NOMINAL = np.array([[0.04, 0.626], [0.101, 0.621]])
RHO = 2.86
STALL_S = DEFAULT.way_round.stall_s
PRIORITY_AXIS = np.array([np.cos(DEFAULT.way_round.priority_axis_rad), np.sin(DEFAULT.way_round.priority_axis_rad)])


def _detour(memory: DetourMemory, robots: np.ndarray = ROBOTS) -> tuple[np.ndarray, DetourMemory]:
    """((2, 2) both robots' detoured nominal velocities, m/s; the memory for the next step)."""
    others = np.vstack([robots, WRECKS])
    absent, moving, standing = NeighbourKind.ABSENT, NeighbourKind.MOVING, NeighbourKind.STANDING
    kinds = np.array([[absent, moving, standing, standing], [moving, absent, standing, standing]], dtype=np.int8)
    body = BodyOffsets(np.full(2, LOOKAHEAD_M), np.full(4, LOOKAHEAD_M))
    v_hat = np.tile(V_HAT, (2, 1))
    rows = build_rows(PARAMS, robots, others, kinds, TARGET, v_hat, Surroundings.one(2),
                      (RHO, RHO / 2), body)
    out, _, memory = detoured_nominal(rows, robots, TARGET, NOMINAL, v_hat, RHO, PARAMS.collision_radius,
                                      0.5 * PARAMS.input_limit, memory=memory, slots=[0, 2])
    return out, memory


def test_of_two_robots_stuck_head_on_at_a_wall_exactly_one_gives_way():
    memory = DetourMemory(PARAMS.control_period_s)
    first, memory = _detour(memory)
    towards = (ROBOTS[1] - ROBOTS[0]) / np.linalg.norm(ROBOTS[1] - ROBOTS[0])
    # Each goes round its wreck towards the gap: into the other.
    assert first[0] @ towards > 0.1 and first[1] @ towards < -0.1
    for _ in range(round(STALL_S / PARAMS.control_period_s) + 2):  # standing still: neither can move
        last, memory = _detour(memory)
    # The one behind along the priority axis turns away; the other keeps on.
    behind = 0 if towards @ PRIORITY_AXIS > 0 else 1
    ahead = 1 - behind
    sign = 1.0 if behind == 0 else -1.0
    assert sign * last[behind] @ towards < -0.1
    assert np.sign(last[ahead] @ towards) == np.sign(first[ahead] @ towards)
    assert list(memory.giving_way) == [[0, 2][behind]]


def test_robots_that_move_do_not_give_way():
    memory = DetourMemory(PARAMS.control_period_s)
    first, memory = _detour(memory)
    steps = round(STALL_S / PARAMS.control_period_s) + 2
    for k in range(steps):
        # Slowly on along the wall, 0.1 m/s in all: not a deadlock.
        last, memory = _detour(memory, ROBOTS + 0.1 * PARAMS.control_period_s * k)
    assert not memory.giving_way and not memory.escaping
    for robot in range(2):  # each still goes round its wreck towards the gap
        towards = ROBOTS[1 - robot] - ROBOTS[robot]
        assert np.sign(last[robot] @ towards) == np.sign(first[robot] @ towards) == 1.0


class _Field:
    """A way field whose free path is short along ``shorter`` and long the other way."""

    cell = 0.1

    def __init__(self, shorter: np.ndarray) -> None:
        self.shorter = shorter

    def with_seen(self, centres, radii):
        return centres, radii

    def stale(self, position, things, target):
        return False

    def ahead(self, position, direction):
        return 1.0 if direction @ self.shorter > 0 else 5.0


def test_the_way_is_read_along_the_tangent_of_the_thing_followed():
    # A robot in a gap between two wrecks, nearer the one (A) than the one
    # it follows (B). Anticlockwise round A is clockwise round B. Read along
    # A's tangent and held along B's, the way flipped whenever the nearer
    # wreck was not the one followed.
    from lttconvoy_ros.core.qp.detour import _tangents
    from lttconvoy_ros.core.qp.wall import Wall
    from lttconvoy_ros.core.qp.way_round import clockwise_round, orient, thing_key
    params = ConvoyParams(formulation='standoff', collision_radius=1.113, sensing_radius=4.013)
    wrecks = np.array([[0.0, 1.75], [0.0, -1.85]])  # A above, nearer; B below
    position = np.array([[0.0, 0.0]])
    target = np.array([-8.0, 0.0])
    kinds = np.full((1, 2), NeighbourKind.STANDING, dtype=np.int8)
    body = BodyOffsets(np.array([LOOKAHEAD_M]), np.full(2, LOOKAHEAD_M))
    rows = build_rows(params, position, wrecks, kinds, target, np.zeros((1, 2)), Surroundings.one(2),
                      (2.0, 1.0), body)
    standing = np.flatnonzero(rows.kind == 3)
    wall = Wall(rows, standing, position, target, 2.0, params.collision_radius, 2)
    assert wall.barrier[0] < wall.barrier[1]  # A is the nearer
    for shorter in (np.array([-1.0, 0.0]), np.array([1.0, 0.0])):
        tangent = _tangents(wall.away, wall.way[wall.owner], wall.into, 2)
        mine = np.arange(2)
        # Following B the shorter way at the last step.
        b_along = tangent[1] if tangent[1] @ shorter > 0 else -tangent[1]
        followed = Followed(int(thing_key(rows.kind[standing][1:], rows.index[standing][1:])[0]),
                            bool(clockwise_round(wall.away[1:], b_along[None, :])[0]))
        orient(wall, mine, tangent, followed, rows.kind == 3, target, 2.0, _Field(shorter))
        assert tangent[1] @ shorter > 0.9


def test_robots_trembling_on_the_spot_stand_still():
    # Held at a wall, a robot trembles: centimetres to and fro at every step.
    memory = DetourMemory(PARAMS.control_period_s)
    for k in range(round(STALL_S / PARAMS.control_period_s) + 2):
        _, memory = _detour(memory, ROBOTS + 0.02 * (k % 2))
    assert len(memory.giving_way) == 1
    assert min(steps for _, steps in memory.still.values()) >= memory.stall_steps


class _Valley:
    """A way field on a 10 x 10 grid of 1 m cells whose distance falls towards (9, 0)."""

    def __init__(self) -> None:
        from lttconvoy_ros.core.qp.wayfinding import WayField
        rows, columns = np.mgrid[0:10, 0:10]
        distance = np.hypot(rows - 0.0, columns - 9.0)
        distance[4:7, 5:8] = np.inf  # a block of wall cells in the way
        self.field = WayField(distance, np.zeros(2), 1.0, np.zeros((0, 2)), np.zeros(0), np.zeros(2))


def test_the_way_field_is_followed_downhill_round_walled_cells():
    field = _Valley().field
    direction = field.downhill(np.array([2.5, 8.5]))  # cell (row 8, column 2): lowest neighbour (7, 3)
    assert np.allclose(direction, np.array([1.0, -1.0]) / np.sqrt(2))
    # Next to the wall: the lowest cell that is not walled in.
    direction = field.downhill(np.array([4.5, 5.5]))
    assert np.allclose(direction, np.array([0.0, -1.0]))
    walled = field.distance.copy()
    walled[:, :] = np.inf
    field.distance = walled
    assert field.downhill(np.array([4.5, 5.5])) is None


def _stalled_alone(wrecks: np.ndarray) -> tuple[np.ndarray, np.ndarray, DetourMemory]:
    """One robot below ``wrecks``, the target beyond them, standing still for
    STALL_S with a way field that leads straight back down, away from them
    (a pocket's way out): (its first detoured nominal, its last, the memory)."""
    from lttconvoy_ros.core.qp.wayfinding import WayField
    params = ConvoyParams(formulation='standoff', collision_radius=1.5, sensing_radius=4.5)
    robot, target = np.array([[0.0, 0.0]]), np.array([0.0, 20.0])
    kinds = np.full((1, len(wrecks)), NeighbourKind.STANDING, dtype=np.int8)
    body = BodyOffsets(np.array([LOOKAHEAD_M]), np.full(len(wrecks), LOOKAHEAD_M))
    v_hat = np.zeros((1, 2))
    nominal = np.array([[0.0, 0.6]])
    rows = build_rows(params, robot, wrecks, kinds, target, v_hat, Surroundings.one(2), (3.0, 1.5), body)

    def step(memory: DetourMemory) -> tuple[np.ndarray, DetourMemory]:
        out, _, memory = detoured_nominal(rows, robot, target, nominal, v_hat, 3.0, params.collision_radius, 0.3,
                                          memory=memory, slots=[0])
        return out[0], memory

    first, memory = step(DetourMemory(params.control_period_s))
    ys, xs = np.mgrid[0:40, 0:40] * 0.5 - 10.0  # cell centres: the robot is at one
    memory.fields[0] = WayField(np.hypot(xs, ys + 15.0), np.array([-10.25, -10.25]), 0.5, np.zeros((0, 2)),
                                np.zeros(0), target.copy())
    memory.fields[0].stale = lambda *args: False  # keep this field
    for _ in range(round(STALL_S / params.control_period_s) + 1):
        last, memory = step(memory)
    return first, last, memory


def test_a_robot_stalled_at_a_wall_of_wrecks_follows_the_way_field():
    first, last, memory = _stalled_alone(np.array([[0.0, 1.8], [2.2, 1.2]]))
    assert abs(first[0]) > 0.1  # round the wall, sideways
    assert last[1] < -0.1 and abs(last[0]) < 0.05  # down the field, out of the pocket
    assert memory.escaping


def test_a_robot_stalled_at_a_lone_post_keeps_to_its_boundary():
    # One thing's boundary always leads round it: no escape.
    first, last, memory = _stalled_alone(np.array([[0.0, 1.8]]))
    assert abs(first[0]) > 0.1 and np.allclose(last, first)
    assert not memory.escaping
