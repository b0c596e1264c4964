"""The per-robot control-barrier-function QP of the paper, and its solvers.

``rows`` builds the constraints, ``standoff`` sizes the standoff circle or
sphere, ``relaxation`` solves the target-and-box relaxation in closed form,
``solvers`` wraps DAQP and OSQP, ``detour`` and ``wayfinding`` steer round
what stands in the way, ``fallback``
decides what a robot does without a usable answer, ``steering`` keeps a
car-like robot's command executable, ``controller`` runs a step for a batch
(:class:`FleetController`) and ``robot`` for one robot (:class:`ConvoyController`).
"""

from __future__ import annotations

from .controller import RELAXATION_MIN_BATCH, FleetController, FleetStep
from .fallback import fallback_command, hard_violation, least_violation_command
from .relaxation import target_and_box_optimum
from .robot import ConvoyController, StepResult
from .rows import ConstraintSet, RowBatch, barrier_rows, build_rows
from .solvers import DAQP_SETTINGS, FEASIBILITY_TOL, OSQP_SETTINGS, DenseSolver, OsqpWorkspace
from .standoff import standoff_radii

__all__ = ['RELAXATION_MIN_BATCH', 'ConvoyController', 'FleetController', 'FleetStep', 'StepResult',
           'fallback_command', 'hard_violation', 'least_violation_command', 'target_and_box_optimum',
           'ConstraintSet', 'RowBatch', 'barrier_rows', 'build_rows', 'standoff_radii',
           'DAQP_SETTINGS', 'FEASIBILITY_TOL', 'OSQP_SETTINGS', 'DenseSolver', 'OsqpWorkspace']
