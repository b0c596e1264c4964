"""The house rules a reader relies on: short functions (or a reason in the
docstring), and parameter docs generated from the parameters. Modules are
split by concept, not by size: there is no module length limit."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / 'lttconvoy_ros'
MAX_FUNCTION_LINES = 60
pytestmark = pytest.mark.linter


def sources() -> list[Path]:
    return sorted(PACKAGE.rglob('*.py'))


def test_long_functions_say_why_in_their_docstring():
    long = []
    for path in sources():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = (node.end_lineno or node.lineno) - node.lineno + 1
                if length > MAX_FUNCTION_LINES and 'Long because' not in (ast.get_docstring(node) or ''):
                    long.append(f'{path.relative_to(ROOT)}:{node.lineno} {node.name} ({length} lines)')
    assert not long, long


def test_the_parameter_reference_is_generated_from_the_parameters():
    from lttconvoy_ros.core.params import markdown_reference
    text = (ROOT / 'docs' / 'parameters.md').read_text()
    assert markdown_reference() in text, 'regenerate docs/parameters.md: python -m lttconvoy_ros.core.params'


def test_the_node_parameter_reference_is_generated_from_the_declarations():
    from lttconvoy_ros.nodes.convoy_parameters import node_reference
    text = (ROOT / 'docs' / 'parameters.md').read_text()
    assert node_reference() in text, 'regenerate docs/parameters.md: python -m lttconvoy_ros.nodes.convoy_parameters'


def test_nothing_sets_a_nodes_attributes_from_outside_its_class():
    """A node is built by its own constructor (collaborators take explicit
    arguments): no function outside a class assigns ``node.<attribute>``."""
    offenders = []
    for path in sorted((PACKAGE / 'nodes').glob('*.py')):
        tree = ast.parse(path.read_text())
        methods = {id(inner) for cls in ast.walk(tree) if isinstance(cls, ast.ClassDef)
                   for inner in ast.walk(cls)}
        for node in ast.walk(tree):
            if isinstance(node, (ast.Assign, ast.AugAssign, ast.AnnAssign)) and id(node) not in methods:
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                for target in targets:
                    for item in ast.walk(target):
                        if isinstance(item, ast.Attribute) and isinstance(item.value, ast.Name) \
                                and item.value.id == 'node':
                            offenders.append(f'{path.relative_to(ROOT)}:{node.lineno}')
    assert not offenders, offenders
