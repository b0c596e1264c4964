"""The standoff formulation's guarantees on fixed seeds (no timings)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from lttconvoy_ros.core.errors import ConvoyParamError
from lttconvoy_ros.core.geometry import Obstacle
from lttconvoy_ros.core.metrics import evaluate
from lttconvoy_ros.core.params import PAPER_2D, ConvoyParams, check, from_mapping
from lttconvoy_ros.core.qp import ConvoyController, barrier_rows, standoff_radii
from lttconvoy_ros.core.scenarios import load_builtin
from lttconvoy_ros.core.simulator import simulate
from lttconvoy_ros.experiments.batch import Case, SuccessCriteria, build_scenario, run_one


@pytest.mark.parametrize('count', range(3, 9))
def test_derived_standoff_fits_the_fleet_on_its_circle(count):
    rho, rho_min = standoff_radii(PAPER_2D, count)
    chord = 2 * rho * math.sin(math.pi / count)
    assert chord == pytest.approx(1.2 * PAPER_2D.collision_radius) and rho_min == pytest.approx(rho / 2)


@pytest.mark.parametrize('count', range(4, 13))
@pytest.mark.parametrize('r', [1.0, 1.5, 2.0])
def test_derived_3d_sphere_keeps_hull_edges_within_sensing_and_room_for_the_fleet(count, r):
    params = ConvoyParams(dimension=3, collision_radius=r, sensing_radius=r + 2.5, eta2=2.5, input_limit=6.0)
    rho, rho_min = standoff_radii(params, count)
    ring, _ = standoff_radii(ConvoyParams(collision_radius=r, sensing_radius=r + 2.5, eta2=2.5), count)
    assert rho <= ring and rho_min == pytest.approx(rho / 2)
    tammes = {4: 109.4712, 5: 90.0, 6: 90.0, 7: 77.8695, 8: 74.8585, 9: 70.5288, 10: 66.1468,
              11: 63.4349, 12: 63.4349}[count]
    # N points fit on the sphere at least 1.2 r apart (with room to spare) ...
    assert 2 * rho * math.sin(math.radians(tammes) / 2) >= 1.2 * r * 1.1 - 1e-9 or rho == ring
    # ... and where they fit on a sphere smaller than R / 2, every chord (hull edge) is shorter than R.
    if 1.1 * 1.2 * r / (2 * math.sin(math.radians(tammes) / 2)) <= 0.46 * params.sensing_radius:
        assert 2 * rho < params.sensing_radius


def test_standoff_parameters_are_validated():
    with pytest.raises(ConvoyParamError, match='keepout_radius=2.0 must be smaller than standoff_radius=1.0'):
        from_mapping({'formulation': 'standoff', 'standoff_radius': 1.0, 'keepout_radius': 2.0})
    with pytest.raises(ConvoyParamError, match='centring_gain must be a finite number >= 0'):
        from_mapping({'centring_gain': -1.0})
    assert standoff_radii(ConvoyParams(standoff_radius=2.0), 3) == (2.0, 1.0)


def test_keepout_is_a_hard_row_and_static_things_use_the_robots_own_velocity():
    params = ConvoyParams(formulation='standoff')
    standoff = (1.0, 0.5)
    v_hat = np.array([0.05, 0.0])
    rows = barrier_rows(params, np.array([0.6, 0.0]), np.zeros((0, 2)), np.zeros(2), v_hat, (),
                        static_neighbours=np.array([[2.4, 0.0]]), standoff=standoff)
    assert rows.labels == ['target', 'keepout', 'static:0']
    assert rows.matrix[1, -1] == 0.0  # no slack on the keep-out
    # Static neighbour 1.8 m away: -e.u <= -gamma (r - d), no v_hat term.
    gamma = 2 * params.input_limit / params.eta2
    assert rows.upper[2] == pytest.approx(-gamma * (1.5 - 1.8))


def test_a_robot_inside_the_keepout_is_pushed_out():
    controller = ConvoyController(ConvoyParams(formulation='standoff'), fleet_size=3)
    result = controller.step([0.2, 0.0], [[3.0, 3.0], [-3.0, 3.0]], [0.0, 0.0], [0.0, 0.0])
    assert not result.fallback and result.u[0] > 0


@pytest.mark.parametrize('case,seed', [
    (Case(2, 3, 'holonomic', 'line', 'plain'), 0),
    (Case(2, 6, 'unicycle', 'circle', 'obstacles'), 0),
    (Case(3, 6, 'holonomic', 'line', 'breakdown'), 2),
])
def test_standoff_reaches_every_objective_where_faithful_does_not(case, seed):
    standoff = run_one(case, seed, 'standoff')
    assert standoff['success'], standoff['checks']
    assert standoff['fallbacks'] == 0
    faithful = run_one(case, seed, 'faithful')
    assert not faithful['success']
    if case.variant != 'breakdown':
        assert faithful['min_inter_robot_m'] >= 1.5 * (1 - SuccessCriteria().collision_ratio)
    # With breakdowns the paper's constraint, which assumes every neighbour
    # moves with v_hat, lets robots run into the broken ones (seen: 1.45 m in
    # 3D at v_d = 1 m/s); the standoff formulation treats them as static.


def test_standoff_scenario_passes_the_papers_objectives():
    scenario = build_scenario(Case(2, 4, 'holonomic', 'line', 'plain'), 3, 'standoff')
    result = simulate(scenario)
    evaluation = evaluate(result.times, result.points, result.target, scenario.params, inputs=result.u)
    assert evaluation.passed, {k: o.value for k, o in evaluation.objectives.items() if not o.passed}


def test_the_papers_obstacle_rows_let_a_robot_into_a_standing_obstacle_and_standoff_keeps_it_out():
    """The paper writes the obstacle rows relative to v_hat (as if obstacles
    moved with the target). Its own obstacle scenario never makes them bind;
    with the first obstacle grown to 1.6 m the faithful fleet goes in, the
    standoff one stays out, and the parameter check says so."""
    paper = load_builtin('paper_3d_obstacles')
    grown = (Obstacle(paper.obstacles[0].center, 1.6),) + paper.obstacles[1:]
    clearance = {}
    for formulation in ('faithful', 'standoff'):
        scenario = replace(paper, obstacles=grown, params=paper.params.replace(formulation=formulation))
        verdict = simulate(scenario).evaluate().objectives['obstacles']
        clearance[formulation] = verdict.value['min_clearance_m']
        warned = [w for w in check(scenario.params, len(grown)).warnings if 'obstacle' in w]
        assert bool(warned) == (formulation == 'faithful')
    assert clearance['faithful'] < -0.1, clearance  # the body 10 cm or more inside
    assert clearance['standoff'] >= 0.0, clearance
    assert not [w for w in check(paper.params).warnings if 'obstacle' in w]  # no obstacles, no warning
