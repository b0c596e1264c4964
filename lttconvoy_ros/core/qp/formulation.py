"""The QP each robot solves, as data: every row family and every term of
the nominal velocity, with the formulations it belongs to and the code that
builds it.

Robot i solves, with z = [u, delta], w = u - v_hat, gamma = 2 zeta / eta2
(:attr:`~lttconvoy_ros.core.params.ConvoyParams.barrier_gain`) and h the
barrier of a row (a distance less its radius, m)::

    min  |u - u_nom|^2 + l delta^2      (faithful: u_nom = v_hat)
    s.t. one row G z <= h per row family below, |u|_inf <= zeta, delta >= 0

The rows are built batched (:func:`.rows.build_rows`, the simulator's and
the controller's) and for one robot in Python floats
(:func:`.one_robot.one_robot_rows`, the node's fast path; the two are
tested equal row for row). :data:`ROW_FAMILIES` names each family's row,
its assumption about the other side, who keeps it and what it guarantees;
:data:`NOMINAL_TERMS` the standoff formulation's liveness terms, none of
which touches a hard row; :class:`~.fallback.FallbackRule` the chain tried
when the QP has no usable answer. ``docs/formulation.md``'s table of the QP is
generated from both (:func:`markdown`), and a test checks that the kinds
the builder emits for each formulation are the ones listed here.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..vocabulary import Formulation, RowKind
from .fallback import FallbackRule

FAITHFUL, STANDOFF = Formulation.FAITHFUL, Formulation.STANDOFF
BOTH = (FAITHFUL, STANDOFF)


@dataclass(frozen=True)
class RowFamily:
    """One family of rows G z <= h of a robot's QP."""

    kind: RowKind
    name: str
    formulations: tuple[Formulation, ...]
    row: str
    """The row as the code builds it (controlled points; radii grown by the body offsets)."""
    other_side: str
    """What the row assumes the other side does (the velocity its barrier is written against)."""
    keeps: str
    """Who keeps it and how hard: slack or none, a share of a pair or all of it."""
    method: str
    """The method it is, and what it guarantees."""
    built_by: str


@dataclass(frozen=True)
class NominalTerm:
    """One term of the standoff formulation's nominal velocity u_nom (or a relaxation of its target row)."""

    name: str
    parameter: str
    term: str
    method: str
    guarantees: str
    built_by: str


ROW_FAMILIES: tuple[RowFamily, ...] = (
    RowFamily(RowKind.TARGET, 'target approach (b)', (FAITHFUL,),
              'a_i . w + eta1 d_i - delta <= 0', 'the target moves at v_hat',
              'slack delta, weight l', "the paper's convergence row: d_i decays at eta1 while feasible",
              'rows.build_rows / one_robot.one_robot_rows'),
    RowFamily(RowKind.TARGET, "standoff sphere (b')", (STANDOFF,),
              'sign(d_i - rho) a_i . w + min(eta1 |d_i - rho|, zeta) - delta <= 0',
              'the target moves at v_hat',
              'slack delta, weight l; loosened by the detour term (below) for a robot whose way out leads away',
              'attraction to the sphere |x - x_d| = rho, saturated at what the box allows',
              'rows.build_rows / one_robot.one_robot_rows'),
    RowFamily(RowKind.KEEPOUT, 'target keep-out (k)', (STANDOFF,),
              '-a_i . w <= gamma (d_i - rho_min - l_i)', 'the target moves at v_hat',
              'no slack; yields first (before any collision row) when the QP is infeasible',
              'a CBF row (Ames et al. 2017): d_i >= rho_min + l_i is forward invariant while feasible',
              'rows.build_rows / one_robot.one_robot_rows'),
    RowFamily(RowKind.NEIGHBOUR, 'moving neighbour (c)', BOTH,
              'faithful: -e_ij . w + gamma (r_ij - d_ij) <= 0; standoff: the same less gamma T |v_hat| '
              '(the reaction margin), and, with the neighbour\'s measured velocity v_j, at most '
              '2 gamma (h_ij - T |v_j|) + e_ij . (v_j - u) taken in full when it is not doing its share',
              'a cooperating neighbour (its controller alive) keeps the same row from its side',
              'no slack; half of the pair each (the paper\'s reciprocal split), or all of it (a pair with a '
              'car-like robot, or a neighbour not doing its share)',
              'a decentralized CBF pair row (Wang, Ames, Egerstedt 2017): d_ij >= r_ij is forward invariant when '
              'both keep their rows; r_ij = r + l_i + l_j keeps the bodies r apart',
              'rows.build_rows / one_robot.one_robot_rows'),
    RowFamily(RowKind.STATIC, 'standing neighbour', BOTH,
              'faithful: as (c), against v_hat; standoff: -e_ij . u + gamma (r_ij - d_ij) <= -e_ij . v_j',
              'standoff: it moves at its measured velocity v_j (0 when it stands): broken, silent, or its '
              'controller not alive',
              'no slack; all of the pair',
              'a CBF row for an uncontrolled obstacle: u = 0 satisfies it against a standing one',
              'rows.build_rows / one_robot.one_robot_rows'),
    RowFamily(RowKind.OBSTACLE, 'obstacle', BOTH,
              'faithful: -e_ik . w + gamma (r_k + l_i - d_ik) <= 0 (the paper\'s Remark, relative to v_hat); '
              'standoff: -e_ik . u + gamma (r_k + l_i - d_ik) <= 0',
              'faithful: the obstacle moves with the target (a robot following the target can enter a '
              'standing one); standoff: it stands',
              'no slack; all of it',
              'a CBF row (standoff: exact for something that stands); where a planar robot\'s point row is '
              'violated, the body\'s row -(n . e) (e . u) <= gamma (|p - c_k| - r_k) joins it (in its place '
              'beyond 2 zeta sqrt(n) T), which u = 0 keeps',
              'rows.build_rows / one_robot.one_robot_rows / bodies.standing_body_rows'),
    RowFamily(RowKind.BODY, 'body distance (planar robots)', BOTH,
              '-(n_ij . e_i) (e_i . u) <= gamma (|p_i - p_j| - r - reach_j), less n_ij . e_j (e_j . v_j) for a '
              'neighbour that does not cooperate; with a pair row that is violated, in its place where by more '
              'than 2 zeta sqrt(n) T',
              "a cooperating neighbour (a car-like one too) keeps the same row; one that does not moves its base "
              "at its point's measured velocity projected on its heading (|v_j| where the heading is not known)",
              'no slack; kept hard by the fallback chain until its last stage (its next to last, which always '
              'answers, holds each pair at no closer)',
              'a CBF row on the bodies (base_link, p = q - l e): the base moves with e e^T u, so u = 0 keeps it '
              'while the bodies are r apart; bodies stay r apart from any start where they are',
              'bodies.with_body_rows'),
    RowFamily(RowKind.ARENA, 'wall', BOTH,
              'n_e . u <= gamma (o_e - margin - l_i - n_e . q_i)', 'the wall stands',
              'no slack; one row per wall of the convex arena',
              'a CBF row: the body stays margin inside every wall; u = 0 satisfies it; where a planar robot\'s '
              'point row is violated, the body\'s row (n_e . e) (e . u) <= gamma (o_e - margin - n_e . p) joins '
              'it (in its place beyond 2 zeta sqrt(n) T)',
              'rows.arena_rows / bodies.standing_body_rows'),
    RowFamily(RowKind.STEERING, 'steering cone (car-like)', (STANDOFF,),
              '|u . e_perp| <= (l / R_min) u . e_theta (forward; the mirrored pair when reversing)',
              'the base turns at most |omega| <= |v| / R_min',
              'hard; two rows through the origin, so u = 0 stays feasible',
              'the executable set of a car through the NID: the barrier rows hold for the velocity the base '
              'really gives its controlled point',
              'steering.steering_rows'),
)
"""Every row family, in the order the builder writes them."""

NOMINAL_TERMS: tuple[NominalTerm, ...] = (
    NominalTerm('target velocity', '', 'v_hat', "the paper's estimator, or the target's own twist",
                'u_nom = v_hat moves with the target', 'controller.FleetController'),
    NominalTerm('centring', 'centring_gain k', '- k (c - x_d), c the working fleet\'s centroid',
                'consensus on the centroid', 'Objective 1 at rest on the sphere (measured, not proven)',
                'controller.FleetController'),
    NominalTerm('spreading', 'spreading_gain k_s', 'k_s zeta sum_j (1 - d_ij / R) e_ij over neighbours within R',
                'a repulsive potential along the sphere', 'an even spread: the target strictly inside the hull '
                '(measured)', 'controller.FleetController'),
    NominalTerm('lift (3D)', '', 'an out-of-plane push, signed by the robot\'s side of the target, fading as '
                'the fleet thickens', 'symmetry breaking', 'a flat 3D fleet gets a hull with an interior',
                'lift.lift'),
    NominalTerm('detour', 'detour_gain', '(1 - w) u_nom + w (v_hat + max(detour_gain zeta, |u_nom - v_hat|) t_k), '
                'and the target row loosened by w for a robot in a notch or whose way round leads away',
                'boundary following of a Bug algorithm (Lumelsky and Stepanov 1987) around standing robots and '
                'obstacles', 'leaves a wreck or a notch instead of resting against it; every barrier row still '
                'holds (only u_nom and the slacked target row change)', 'detour.detoured_nominal'),
    NominalTerm('which way round', '', 'the tangent t_k along which the free path to the standoff circle is '
                'shorter', 'a wavefront navigation function on a grid (NF1, Latombe 1991)',
                'out of dead-end pockets of wrecks where a fixed way round leads into a corner (2D)',
                'wayfinding.way_field'),
    NominalTerm('give way', '', 'the other way round for the robot of lower priority when two need the same gap',
                'priority-based give-way', 'no two robots stall nose to nose in one gap', 'way_round.gives_way'),
    NominalTerm('slide along body contacts', '', 'u_nom less min(0, n_ij . u_nom) n_ij for each body within '
                '2 zeta sqrt(n) T of r whose point row is violated',
                "the projection a point row's QP makes, done for the body row, which bounds only the speed along "
                'the heading', 'a planar robot in body contact turns along it instead of into it, and does not '
                'stand at h = 0 for good (measured on depot starts)', 'bodies.slid_along_contacts'),
    NominalTerm('a car going round', 'detour_gain', "a car-like robot's tracking reference: the heading and speed "
                'of its detoured u_nom, no position error, while its detour follows a post or a robot that stands',
                'the boundary following above, through the tracking law a car can execute',
                'a car goes round a post or a wreck between it and its place instead of being held at it '
                '(tested: held for good without it)', 'steering.tracking_reference'),
    NominalTerm('a car backing out', 'back_out_s', "a car-like robot's tracking reference after its filter held it "
                'still for stall_s while its law asked to move: the other way on full lock for back_out_s',
                'escape from an equilibrium the safety filter itself makes (Reis, Aguiar and Tabuada 2021): a '
                'multi-point turn', 'a car nose-on to a wall or a thing turns out of it; every barrier row still '
                "holds (the command is still the filter's)", 'backing_out.watch'),
)
"""The standoff formulation's liveness terms (the faithful one's u_nom is v_hat alone)."""


def markdown() -> str:
    """The tables of docs/formulation.md's section on the QP as the code solves it."""
    lines = ['| row | formulations | row as built | the other side | kept | method, guarantee | built by |',
             '|---|---|---|---|---|---|---|']
    for family in ROW_FAMILIES:
        cells = [family.name, ', '.join(f.value for f in family.formulations), f'`{family.row}`', family.other_side,
                 family.keeps, family.method, f'`{family.built_by}`']
        lines.append('| ' + ' | '.join(cell.replace('|', '\\|') for cell in cells) + ' |')
    lines += ['', '| nominal term (standoff) | parameter | term | method | what it gives | built by |',
              '|---|---|---|---|---|---|']
    for term in NOMINAL_TERMS:
        cells = [term.name, f'`{term.parameter}`' if term.parameter else '', f'`{term.term}`', term.method,
                 term.guarantees, f'`{term.built_by}`']
        lines.append('| ' + ' | '.join(cell.replace('|', '\\|') for cell in cells) + ' |')
    lines += ['', '| when the QP has no usable answer, in order (.fallback) '
              '| keeps every collision barrier by construction |', '|---|---|']
    lines += [f'| {rule.value} | {"yes" if rule.keeps_every_barrier else "no"} |' for rule in FallbackRule]
    return '\n'.join(lines)


if __name__ == '__main__':
    print(markdown())
