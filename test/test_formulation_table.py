"""The QP as data: the formulation table names every row family the builder
emits, for each formulation, and docs/formulation.md carries it as generated."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from lttconvoy_ros.core.geometry import Obstacle, arena_from_flat
from lttconvoy_ros.core.params import ConvoyParams
from lttconvoy_ros.core.qp import liveness
from lttconvoy_ros.core.qp.formulation import ROW_FAMILIES, markdown
from lttconvoy_ros.core.qp.rows import build_rows
from lttconvoy_ros.core.qp.steering import steering_rows
from lttconvoy_ros.core.qp.surroundings import Surroundings
from lttconvoy_ros.core.vocabulary import KIND_MOVING, KIND_STANDING, Formulation, RowKind

ROOT = Path(__file__).resolve().parents[1]


def _emitted(formulation: Formulation) -> set[RowKind]:
    """The row kinds one robot's QP gets with a moving and a standing neighbour, an obstacle and walls."""
    params = ConvoyParams(formulation=formulation.value, sensing_radius=4.4)
    positions = np.array([[0.0, 0.0]])
    others = np.array([[2.0, 0.0], [0.0, 2.0]])
    kinds = np.array([[KIND_MOVING, KIND_STANDING]])
    standoff = (2.0, 1.0) if formulation is Formulation.STANDOFF else None
    rows = build_rows(params, positions, others, kinds, np.array([3.0, 3.0]), np.zeros((1, 2)),
                      Surroundings.one(2, [Obstacle((-2.0, 0.0), 0.5)],
                                       arena_from_flat([-10.0, -10.0, 10.0, -10.0, 10.0, 10.0, -10.0, 10.0], 0.0)),
                      standoff)
    return {RowKind(kind) for kind in rows.kind.tolist()}


def test_every_row_kind_has_its_family_and_the_builder_emits_only_listed_ones():
    assert {family.kind for family in ROW_FAMILIES} == set(RowKind)
    for formulation in Formulation:
        listed = {family.kind for family in ROW_FAMILIES if formulation in family.formulations}
        # The steering cone is added by the car-like robots' filter, the body rows by their own pass
        # (where a pair's point row is violated: test_bodies.py), not by build_rows.
        assert _emitted(formulation) == listed - {RowKind.STEERING, RowKind.BODY}, formulation
    assert {f.kind for f in ROW_FAMILIES if Formulation.FAITHFUL not in f.formulations} >= {RowKind.KEEPOUT,
                                                                                            RowKind.STEERING}


def test_the_steering_cone_keeps_standing_still_feasible():
    cone = steering_rows(0.3, 0.2, 1.0, 2)
    assert cone.shape[0] == 2 and np.all(cone[:, :2] @ np.zeros(2) <= 0.0)


def test_the_formulation_doc_carries_the_generated_tables():
    text = (ROOT / 'docs' / 'formulation.md').read_text()
    assert markdown() in text, 'regenerate docs/formulation.md: python -m lttconvoy_ros.core.qp.formulation'
    assert liveness.markdown() in text, 'regenerate docs/formulation.md: python -m lttconvoy_ros.core.qp.liveness'


def test_every_liveness_setting_is_read_by_its_part():
    """No setting in the table that the code does not use (the part's module reads each field)."""
    modules = {'boundary_following': ('detour.py', 'wall.py'), 'way_round': ('way_round.py',),
               'wavefront': ('wayfinding.py',), 'lift': ('lift.py',), 'backing_out': ('backing_out.py',)}
    package = ROOT / 'lttconvoy_ros' / 'core' / 'qp'
    for part in dataclasses.fields(liveness.LivenessSettings):
        source = ''.join((package / name).read_text() for name in modules[part.name])
        for item in dataclasses.fields(getattr(liveness.DEFAULT, part.name)):
            assert f'.{item.name}' in source, f'{part.name}.{item.name} is not read by {modules[part.name]}'
