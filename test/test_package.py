"""The package as a ROS 2 package: every dependency key resolves with rosdep,
every import is declared, and the launch files name only what exists.

``launch`` cannot be installed here, so the launch files are checked by
reading them (executables, parameter files, arguments) and through the
launch-free plan that sim_fleet.launch.py turns into Node actions."""

from __future__ import annotations

import ast
import importlib.metadata
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import yaml

from lttconvoy_ros.core.scenarios import load_builtin
from lttconvoy_ros.fleet.launch_plan import sim_fleet_plan

ROOT = Path(__file__).resolve().parents[1]
# Keys checked against rosdistro (jazzy/distribution.yaml for the ROS
# packages; rosdep/python.yaml for the Python keys).
ROSDISTRO_JAZZY_PACKAGES = {'rclpy', 'builtin_interfaces', 'rcl_interfaces', 'rosgraph_msgs', 'geometry_msgs',
                            'nav_msgs', 'sensor_msgs', 'std_msgs', 'diagnostic_msgs', 'visualization_msgs', 'launch',
                            'launch_ros'}
ROSDISTRO_PYTHON_KEYS = {'python3-numpy', 'python3-scipy', 'python3-yaml', 'python3-matplotlib', 'python3-tqdm',
                         'python3-pytest', 'python3-rosbags-pip', 'quadprog-pip'}
# Which key provides each imported top-level module.
IMPORT_KEYS = {'rclpy': 'rclpy', 'builtin_interfaces': 'builtin_interfaces', 'rcl_interfaces': 'rcl_interfaces',
               'rosgraph_msgs': 'rosgraph_msgs', 'geometry_msgs': 'geometry_msgs', 'nav_msgs': 'nav_msgs',
               'sensor_msgs': 'sensor_msgs', 'std_msgs': 'std_msgs', 'diagnostic_msgs': 'diagnostic_msgs',
               'visualization_msgs': 'visualization_msgs', 'launch': 'launch', 'launch_ros': 'launch_ros',
               'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
               'matplotlib': 'python3-matplotlib', 'tqdm': 'python3-tqdm', 'rosbags': 'python3-rosbags-pip',
               'osqp': 'python3-osqp-pip', 'daqp': 'python3-daqp-pip', 'mcap': 'python3-mcap-pip',
               'quadprog': 'quadprog-pip', 'pytest': 'python3-pytest', 'distributed': 'python3-distributed-pip'}
# The timing benchmarks' optional baselines (setup.py extra 'bench'), imported only when asked for.
OPTIONAL_IMPORTS = {'cvxpy', 'quadprog'}
# Batch studies on a Dask cluster (setup.py extra 'cluster'), imported only with lttconvoy-batch --scheduler.
OPTIONAL_RUN_IMPORTS = {'distributed'}


def declared_keys() -> dict[str, set[str]]:
    root = ElementTree.parse(ROOT / 'package.xml').getroot()
    kinds: dict[str, set[str]] = {}
    for element in root:
        if element.tag.endswith('depend'):
            kinds.setdefault(element.tag, set()).add((element.text or '').strip())
    return kinds


def shipped_rosdep() -> dict:
    return yaml.safe_load((ROOT / 'rosdep' / 'lttconvoy.yaml').read_text())


def imported_modules(folder: Path) -> set[str]:
    modules = set()
    for path in folder.rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                modules |= {alias.name.split('.')[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                modules.add(node.module.split('.')[0])
    local = {'lttconvoy_ros', 'benchmarks', 'conftest', 'ros_harness', 'tag_bags'}
    return modules - set(sys.stdlib_module_names) - local


def test_every_dependency_key_resolves_with_rosdistro_or_the_shipped_rosdep_file():
    shipped = shipped_rosdep()
    keys = set().union(*declared_keys().values())
    unresolved = keys - ROSDISTRO_JAZZY_PACKAGES - ROSDISTRO_PYTHON_KEYS - set(shipped)
    assert not unresolved, f'no rosdep definition for {unresolved}'
    # The shipped keys are not shadowing rosdistro's, and resolve on Ubuntu to pip packages.
    assert not set(shipped) & (ROSDISTRO_JAZZY_PACKAGES | ROSDISTRO_PYTHON_KEYS)
    for key, rules in shipped.items():
        packages = rules['ubuntu']['pip']['packages']
        assert packages and all(isinstance(p, str) for p in packages), key
        # What the key installs is what this environment runs with.
        for package in packages:
            assert importlib.metadata.version(package), package


def test_every_import_is_declared_in_package_xml():
    kinds = declared_keys()
    run = kinds.get('exec_depend', set()) | kinds.get('depend', set())
    test = run | kinds.get('test_depend', set())
    for folder, allowed, optional in ((ROOT / 'lttconvoy_ros', run, OPTIONAL_RUN_IMPORTS),
                                      (ROOT / 'launch', run, set()), (ROOT / 'test', test, set()),
                                      (ROOT / 'benchmarks', test, OPTIONAL_IMPORTS)):
        for module in imported_modules(folder) - optional:
            assert module in IMPORT_KEYS, f'{folder.name}: no rosdep key known for import {module!r}'
            assert IMPORT_KEYS[module] in allowed, f'{folder.name} imports {module}: declare {IMPORT_KEYS[module]}'
    # Nothing declared that nothing imports (the launch packages are used by the launch files).
    used = {IMPORT_KEYS[m] for m in imported_modules(ROOT / 'lttconvoy_ros') | imported_modules(ROOT / 'launch')
            if m in IMPORT_KEYS}
    assert run - used == set(), f'declared but never imported: {run - used}'


def console_scripts() -> set[str]:
    text = (ROOT / 'setup.py').read_text()
    return set(re.findall(r"'([\w-]+) = lttconvoy_ros\.", text))


def launch_file(name: str) -> ast.Module:
    return ast.parse((ROOT / 'launch' / name).read_text())


def keyword_strings(tree: ast.Module, keyword: str) -> list[str]:
    return [k.value.value for node in ast.walk(tree) if isinstance(node, ast.Call)
            for k in node.keywords if k.arg == keyword and isinstance(k.value, ast.Constant)]


def test_launch_files_name_existing_executables_files_and_declared_arguments():
    scripts = console_scripts()
    for name in ('robot.launch.py', 'sim_fleet.launch.py', 'base_station.launch.py'):
        tree = launch_file(name)
        assert any(isinstance(n, ast.FunctionDef) and n.name == 'generate_launch_description' for n in tree.body)
        assert set(keyword_strings(tree, 'package')) == {'lttconvoy_ros'}
        assert set(keyword_strings(tree, 'executable')) <= scripts
        in_package = [n.args for n in ast.walk(tree) if isinstance(n, ast.Call)
                      and getattr(n.func, 'id', '') == 'ExecutableInPackage']
        assert all(args[0].value in scripts and args[1].value == 'lttconvoy_ros' for args in in_package), name
        declared = argument_names(tree)
        used = {n.args[0].value for n in ast.walk(tree) if isinstance(n, ast.Call) and n.args
                and getattr(n.func, 'id', '') in ('LaunchConfiguration', 'value')
                and isinstance(n.args[0], ast.Constant)}
        assert used and used <= declared, (name, used - declared)
    # The discovery server through the package's exec wrapper (Ctrl-C reaches the server), never `fastdds`.
    base = (ROOT / 'launch' / 'base_station.launch.py').read_text()
    assert "ExecutableInPackage('discovery_server', 'lttconvoy_ros')" in base and "'fastdds'" not in base
    robot = (ROOT / 'launch' / 'robot.launch.py').read_text()
    assert "'convoy_node'" in robot and (ROOT / 'config' / 'real_fleet_example.yaml').exists()
    # The robot launch's switches are parameters the convoy node declares.
    from lttconvoy_ros.nodes import convoy_parameters
    source = Path(convoy_parameters.__file__).read_text()
    for parameter in ('cmd_vel_stamped', 'start_enabled'):
        assert f"'{parameter}'" in source
    recorder = Path(convoy_parameters.__file__).with_name('recorder.py').read_text()
    for parameter in ('output', 'fleet', 'shared_topics'):
        assert f"'{parameter}'" in recorder


def argument_names(tree: ast.Module) -> set[str]:
    """The names in the launch file's ARGUMENTS table (name, default, description)."""
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], 'id', '') == 'ARGUMENTS':
            return {row.elts[0].value for row in node.value.elts}
    return set()


def test_the_sim_fleet_plan_starts_every_robot_in_its_namespace(tmp_path):
    params, nodes = sim_fleet_plan('paper_2d_case1', 'standoff', str(tmp_path / 'bag'), folder=tmp_path)
    robots = load_builtin('paper_2d_case1').robot_names
    assert {n.executable for n in nodes} <= console_scripts()
    assert {(n.name, n.namespace) for n in nodes if n.executable == 'convoy_node'} == \
        {(f'convoy_{r}', f'/{r}') for r in robots}
    assert any(n.executable == 'recorder' for n in nodes)
    data = yaml.safe_load(params.read_text())
    for node in nodes:
        values = data[f'{node.namespace}/{node.name}']['ros__parameters']
        if node.executable == 'convoy_node':
            assert values['robot_name'] == node.namespace[1:] and values['start_enabled'] is True
            assert values['formulation'] == 'standoff' and values['arena']
    # Without an output, no recorder.
    _, quiet = sim_fleet_plan('demo_2d', folder=tmp_path)
    assert not any(n.executable == 'recorder' for n in quiet)


def test_the_shipped_rosdep_file_resolves_with_rosdep_itself(tmp_path):
    """rosdep, given only the shipped file as a source (offline), resolves
    every key of it to its pip package on Ubuntu 24.04 and Debian."""
    sources = tmp_path / 'sources.list.d'
    sources.mkdir()
    (sources / '50-lttconvoy.list').write_text(f"yaml file://{ROOT / 'rosdep' / 'lttconvoy.yaml'}\n")
    index = tmp_path / 'index-v4.yaml'
    index.write_text('%YAML 1.1\n---\ndistributions: {}\ntype: index\nversion: 4\n')
    env = dict(os.environ, ROSDEP_SOURCE_PATH=str(sources), ROS_HOME=str(tmp_path / 'home'),
               ROSDISTRO_INDEX_URL=f'file://{index}', ROS_PYTHON_VERSION='3')
    rosdep = str(Path(sys.executable).parent / 'rosdep')
    done = subprocess.run([rosdep, 'update'], capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    for key, rules in shipped_rosdep().items():
        for os_name in ('ubuntu:noble', 'debian:bookworm'):
            done = subprocess.run([rosdep, 'resolve', key, f'--os={os_name}'], capture_output=True, text=True,
                                  env=env, timeout=60)
            assert done.returncode == 0, done.stdout + done.stderr
            lines = done.stdout.split('\n')
            assert lines[0] == '#pip' and lines[1].split() == rules['ubuntu']['pip']['packages'], done.stdout


def test_the_nodes_start_without_the_heavy_libraries_they_do_not_need():
    """A convoy node imports neither scipy (its estimator has its own small
    matrix exponential; the RViz hull imports scipy when first drawn) nor
    rosbags (recording only) nor osqp (only when selected)."""
    heavy = ('scipy', 'rosbags', 'osqp')
    for module in ('lttconvoy_ros.nodes.convoy_node', 'lttconvoy_ros.nodes.fake_robot',
                   'lttconvoy_ros.nodes.virtual_target'):
        probe = (f'import sys, {module}; '
                 f'print(",".join(m for m in {heavy!r} if m in sys.modules))')
        loaded = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True, check=True)
        assert loaded.stdout.strip() == '', f'{module} imports {loaded.stdout.strip()}'
