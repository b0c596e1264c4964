"""Scenario files and built-in scenarios: parsing, validation, seeded starts."""


import numpy as np
import pytest

from lttconvoy_ros.core.errors import ScenarioError
from lttconvoy_ros.core.params import derived_sensing_radius
from lttconvoy_ros.core.scenarios import (
    builtin_names,
    load_builtin,
    load_scenario_file,
    scenario_from_dict,
    scenario_to_dict,
    scenario_warnings,
    with_overrides,
)
from lttconvoy_ros.core.simulator import simulate


def test_every_builtin_scenario_parses():
    names = builtin_names()
    assert {'paper_2d_case1', 'paper_3d_line_a', 'paper_3d_circle_a', 'paper_3d_breakdown_46',
            'paper_3d_breakdown_25', 'paper_3d_obstacles'} <= set(names)
    for name in names:
        assert load_builtin(name).robots


def test_seeded_random_starts_are_reproducible_and_respect_separation():
    a = load_builtin('random_2d_n3', seed=7)
    b = load_builtin('random_2d_n3', seed=7)
    c = load_builtin('random_2d_n3', seed=8)
    assert a.robots == b.robots and a.robots != c.robots
    positions = np.array([robot.position for robot in a.robots])
    d = np.linalg.norm(positions[:, None] - positions[None], axis=2) + np.eye(3) * 10
    assert d.min() > 1.6


def test_scenario_file_round_trip_and_errors(tmp_path):
    path = tmp_path / 'fleet.yaml'
    path.write_text("""
name: mine
duration_s: 2
robots:
  - {name: a, position: [0, 0]}
  - {name: b, position: [3, 0]}
  - {name: c, position: [0, 3]}
target: {motion: static, start: [1, 1]}
""")
    scenario = load_scenario_file(path)
    assert scenario.robot_names == ['a', 'b', 'c'] and scenario.duration_s == 2
    assert simulate(scenario).points.shape == (41, 3, 2)
    with pytest.raises(ScenarioError, match='cannot keep up'):
        scenario_from_dict({'robots': [{'position': [0, 0]}],
                            'target': {'motion': 'line', 'start': [0, 0], 'velocity': [0.3, 0]}})
    with pytest.raises(ScenarioError, match='unknown scenario keys'):
        scenario_from_dict({'robot': []})
    with pytest.raises(ScenarioError, match='Assumption 3'):
        scenario_from_dict({'params': {'sensing_radius': 3.0}, 'robots': [{'position': [0, 0]}]})

    with pytest.raises(ScenarioError, match='not valid YAML'):
        bad = tmp_path / 'bad.yaml'
        bad.write_text('robots: [')
        load_scenario_file(bad)


def test_a_scenario_without_sensing_radius_gets_the_radius_the_node_derives():
    """Planar robots' bodies sit a look-ahead behind their controlled points:
    R left out is derived as the node derives it (4.4 m with the paper's
    numbers), not the points' 4 m, which the bodies' check would refuse."""
    fleet = {'robot_model': 'unicycle', 'params': {'formulation': 'standoff'},
             'robots': [{'name': 'a', 'position': [0, 0]}, {'name': 'b', 'position': [3, 0]},
                        {'name': 'c', 'position': [0, 3]}]}
    scenario = scenario_from_dict(fleet)
    assert scenario.params.sensing_radius == pytest.approx(4.4)
    assert scenario.params.sensing_radius == derived_sensing_radius(scenario.params, scenario.params.lookahead)
    with pytest.raises(ScenarioError, match='raise R to 4.4'):            # one given is checked, not changed
        scenario_from_dict({**fleet, 'params': {'formulation': 'standoff', 'sensing_radius': 4.0}})
    points = scenario_from_dict({**fleet, 'robot_model': 'holonomic'})
    assert points.params.sensing_radius == 4.0


ARENA_SCENARIO = {
    'name': 'walls', 'duration_s': 20, 'robot_model': 'unicycle',
    'params': {'dimension': 2, 'sensing_radius': 4.4, 'formulation': 'standoff'},
    'robots': [{'name': 'a', 'position': [1.0, 1.0]}, {'name': 'b', 'position': [4.0, 1.0]},
               {'name': 'c', 'position': [2.5, 4.0]}],
    'target': {'motion': 'line', 'start': [2.0, 2.5], 'velocity': [0.03, 0.0]},
    'arena': {'vertices': [[0, 0], [5, 0], [5, 5], [0, 5]], 'margin': 0.3},
}


def test_an_arena_is_checked_at_load_and_kept_in_the_recorded_form():
    scenario = scenario_from_dict(ARENA_SCENARIO)
    assert scenario.arena is not None and scenario.arena.margin == 0.3
    assert scenario_from_dict(scenario_to_dict(scenario)).arena == scenario.arena
    outside = dict(ARENA_SCENARIO, robots=[*ARENA_SCENARIO['robots'][:2], {'name': 'c', 'position': [4.9, 4.0]}])
    with pytest.raises(ScenarioError, match='robot c starts .* outside the arena'):
        scenario_from_dict(outside)
    with pytest.raises(ScenarioError, match='the target leaves the arena .* at t = 0.0 s'):
        scenario_from_dict(dict(ARENA_SCENARIO, target={'motion': 'static', 'start': [0.1, 2.5]}))
    with pytest.raises(ScenarioError, match='the target leaves the arena .* at t = 1[0-9].[0-9] s'):
        scenario_from_dict(dict(ARENA_SCENARIO, target={'motion': 'line', 'start': [2.0, 2.5], 'velocity': [0.15, 0]}))
    with pytest.raises(ScenarioError, match='arena'):
        scenario_from_dict(dict(ARENA_SCENARIO, arena={'vertices': [[0, 0], [1, 0]]}))
    with pytest.raises(ScenarioError, match='arena must be a mapping'):
        scenario_from_dict(dict(ARENA_SCENARIO, arena={'walls': []}))


def test_random_starts_are_drawn_inside_the_arena():
    data = dict(ARENA_SCENARIO, robots=None, random_start={'count': 4, 'half_width': 4.0, 'min_separation': 1.6})
    for seed in range(5):
        scenario = scenario_from_dict(data, seed=seed)
        assert all(scenario.arena.clearance(np.array(r.position)) >= 0 for r in scenario.robots)


def test_every_body_stays_inside_the_walls_in_both_formulations():
    for formulation in ('faithful', 'standoff'):
        data = dict(ARENA_SCENARIO, params=dict(ARENA_SCENARIO['params'], formulation=formulation))
        result = simulate(scenario_from_dict(data))
        objective = result.evaluate().objectives['arena']
        assert objective.passed, objective.value
        assert objective.value['min_room_beyond_margin_m'] >= -0.015


GOOD = {'name': 'ok', 'duration_s': 20, 'params': {'dimension': 2},
        'robots': [{'name': 'a', 'position': [0.0, -3.0]}, {'name': 'b', 'position': [3.0, 0.0]},
                   {'name': 'c', 'position': [-3.0, 2.0]}, {'name': 'd', 'position': [-3.0, -2.0]}],
        'target': {'motion': 'line', 'start': [0.0, 0.0], 'velocity': [0.05, 0.0]},
        'obstacles': [{'center': [8.0, 8.0], 'radius': 0.5}],
        'breakdowns': [{'robot': 'a', 'time_s': 5.0}]}


def changed(path: str, value):
    """GOOD with one entry replaced (path 'key' or 'key.index.key'); value None deletes it."""
    import copy
    data = copy.deepcopy(GOOD)
    *parents, leaf = [int(p) if p.isdigit() else p for p in path.split('.')]
    node = data
    for key in parents:
        node = node[key]
    if value is None:
        del node[leaf]
    else:
        node[leaf] = value
    return data


@pytest.mark.parametrize('path,value,needle', [
    ('target.vel', [0.05, 0.0], "unknown keys ['vel']"),
    ('target', {'motion': 'static', 'start': [0.0, 0.0], 'velocity': [1.0, 0.0]}, "unknown keys ['velocity']"),
    ('robots.0.headng', 1.0, "unknown keys ['headng']"),
    ('obstacles.0.radus', 1.0, "unknown keys ['radus']"),
    ('breakdowns.0.tme_s', 1.0, "unknown keys ['tme_s']"),
    ('breakdowns', {'robot': 'a', 'time_s': 1.0}, 'breakdowns must be a list'),
    ('breakdowns.0.time_s', -1.0, 'outside the run'),
    ('breakdowns', [{'robot': 'a', 'time_s': 1.0}, {'robot': 'a', 'time_s': 2.0}], 'breaks down once'),
    ('breakdowns', [{'robot': r, 'time_s': 1.0} for r in 'ab'], 'keep working'),
    ('robots.1.position', [0.0, -3.0], 'closer than collision_radius'),
    ('robots', [{'name': 'a', 'position': [0.0, -3.0]}, {'name': 'b', 'position': [3.0, 0.0]}], 'at least 3 robots'),
    ('obstacles.0', {'center': [3.0, 0.2], 'radius': 0.5}, 'inside the obstacle'),
    ('robots', 'three', 'robots must be a list'),
    ('duration_s', -5, 'duration_s'),
])
def test_mistakes_in_a_scenario_file_are_named(path, value, needle):
    scenario_from_dict(GOOD)  # the unchanged one is fine
    with pytest.raises(ScenarioError, match=None) as caught:
        scenario_from_dict(changed(path, value))
    assert needle in str(caught.value), str(caught.value)


@pytest.mark.parametrize('random_start,needle', [({'cnt': 3}, "unknown keys ['cnt']"),
                                                 ({'count': 'three'}, 'random_start.count'),
                                                 ({'count': 2}, 'at least 3 robots'),
                                                 ({'count': 3, 'min_separation': 0.3}, 'closer than')])
def test_mistakes_in_random_start_are_named(random_start, needle):
    data = {k: v for k, v in GOOD.items() if k not in ('robots', 'breakdowns')}
    data['random_start'] = {'seed': 0, 'half_width': 0.8, **random_start}
    with pytest.raises(ScenarioError) as caught:
        scenario_from_dict(data)
    assert needle in str(caught.value), str(caught.value)


def test_overrides_meet_the_same_checks():
    from lttconvoy_ros.core.scenarios import with_overrides
    with pytest.raises(ScenarioError, match='duration_s'):
        with_overrides(load_builtin('demo_2d'), duration_s=-5.0)
    # The paper's arena: its target reaches the east wall's margin at 65 s.
    with pytest.raises(ScenarioError, match='leaves the arena'):
        with_overrides(load_builtin('paper_2d_case1'), duration_s=80.0)
    assert with_overrides(load_builtin('demo_2d'), duration_s=5.0).duration_s == 5.0


def test_a_scenario_says_where_its_target_path_leaves_the_ring_too_little_room():
    """The paper's case 1 arena: the target starts 0.5 m from the west wall
    and drives east at 0.06 m/s for 40 s; the ring needs 1.52 m, and towards
    the east wall 0.375 m more. Case 2 has no walls; the paper's QP has no ring."""
    said = [w for w in scenario_warnings(load_builtin('paper_2d_case1')) if 'too little room' in w]  # standoff
    assert len(said) == 1 and '0.0-16.9 s, 33.5-40.0 s' in said[0]
    assert not [w for w in scenario_warnings(load_builtin('paper_2d_case2')) if 'too little room' in w]
    assert not [w for w in scenario_warnings(with_overrides(load_builtin('paper_2d_case1'), formulation='faithful'))
                if 'too little room' in w]
