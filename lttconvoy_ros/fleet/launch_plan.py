"""What ``launch/sim_fleet.launch.py`` starts: the nodes of a simulated fleet
from a scenario, and their parameter file. ROS-free (and launch-free), so
that it is tested here; the launch file only turns the plan into
``launch_ros`` Node actions."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..core.scenarios import load_builtin, load_scenario_file, with_overrides
from .runner import node_parameters, robot_namespace, write_parameter_file


@dataclass(frozen=True)
class PlannedNode:
    name: str
    """The node's name (and its key in the parameter file, with ``namespace``)."""
    executable: str
    """A console script of this package, as ``ros2 run lttconvoy_ros`` finds it."""
    namespace: str


def sim_fleet_plan(scenario: str, formulation: str = 'standoff', output: str = '',
                   folder: str | Path | None = None) -> tuple[Path, list[PlannedNode]]:
    """(parameter file, nodes) of ``scenario`` (a built-in name or a YAML
    path): per robot a fake_robot and a convoy_node in its namespace, the
    virtual target, and a recorder into ``output`` unless it is ''."""
    loaded = load_scenario_file(scenario) if scenario.endswith(('.yaml', '.yml')) else load_builtin(scenario)
    loaded = with_overrides(loaded, formulation=formulation)
    parameters = node_parameters(loaded, Path(output or 'unused'))
    nodes = [PlannedNode('virtual_target', 'virtual_target', '')]
    for robot in loaded.robot_names:
        nodes.append(PlannedNode(f'fake_{robot}', 'fake_robot', robot_namespace(robot)))
        nodes.append(PlannedNode(f'convoy_{robot}', 'convoy_node', robot_namespace(robot)))
    if output:
        nodes.append(PlannedNode('recorder', 'recorder', ''))
    else:
        parameters.pop('recorder')
    folder = Path(folder or tempfile.mkdtemp(prefix='lttconvoy_launch_'))
    path = folder / f'{loaded.name}_params.yaml'
    write_parameter_file(path, parameters, loaded.robot_names)
    return path, nodes
