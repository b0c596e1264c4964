"""Linters as tests: ruff (pycodestyle, pyflakes, bugbear, complexity, import
order) on the package and the tests, mypy on the ROS-free core, and the
layering: nothing outside ``nodes`` imports rclpy."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.linter


def test_ruff_finds_nothing():
    done = subprocess.run([sys.executable, '-m', 'ruff', 'check', '--no-cache', '--select', 'E,W,F,B,C90,I',
                           '--line-length', '120', str(ROOT / 'lttconvoy_ros'), str(ROOT / 'test'),
                           str(ROOT / 'launch'), str(ROOT / 'benchmarks')],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr


def test_mypy_finds_nothing_in_the_core():
    done = subprocess.run([sys.executable, '-m', 'mypy', '--config-file', str(ROOT / 'setup.cfg'),
                           '--no-incremental', str(ROOT / 'lttconvoy_ros' / 'core')],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stdout + done.stderr


def test_only_the_nodes_import_rclpy():
    """Every module of the ROS-free rooms imports without rclpy loading."""
    code = ('import importlib, pkgutil, sys, lttconvoy_ros\n'
            'for info in pkgutil.walk_packages(lttconvoy_ros.__path__, "lttconvoy_ros."):\n'
            '    if not info.name.startswith("lttconvoy_ros.nodes"):\n'
            '        importlib.import_module(info.name)\n'
            'print(sorted(m for m in sys.modules if m.startswith("lttconvoy_ros")).__len__(), "rclpy" in sys.modules)')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    count, loaded = done.stdout.split()
    assert int(count) >= 40 and loaded == 'False'
