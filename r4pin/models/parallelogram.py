"""The parallelogram-level R4: both rods of every leg, a free plate, eight
redundant loops, closed by Pinocchio's proximal constraint dynamics.

:class:`~r4pin.models.closed_loop.ClosedLoopModel` rests on two reductions (docs/model.md §2):
the plate only translates, and each parallelogram is one equivalent rod.
This model makes neither. Its tree (:mod:`r4pin.models.description_parallelogram`)
has 26 DoF: four motors, two rods per leg (each on a spin-free universal
joint at B_i ± (w/2)·t_i, mass Mforearm/2, thin uniform rod) and the plate on
a free-flyer joint (mass Mtp, disc inertia); eight 3-D closures tie the tip of
every rod to its own point C_i ± (w/2)·t_i on the plate. Nothing forbids the
plate to rotate except those closures: if the parallelograms did not do their
job the plate would turn.

Redundancy. The 24 closure equations have rank 23 on this 3-DoF mechanism
(26 − 3): for leg i the difference of its two rod closures only forbids a
plate rotation about t_i × d_i (d_i the rods' common direction), and four
such axes span the three rotations once too often. The left null vector of
J is an internal load: equal and opposite forces along the two rods of each
leg whose couples on the plate cancel over the four legs. It moves nothing,
and no equation fixes its size. Pinocchio's ``constraintDynamics`` with
``mu = 0`` factorises the singular KKT matrix (NaN at some states, round-off
luck at others); with ``mu > 0`` it runs proximal iterations

    (J·M⁻¹·Jᵀ + μ·I)·λ_{k+1} = −(γ + J·M⁻¹·(τ − h)) + μ·λ_k,

whose accelerations converge like (μ/(μ + σ))^k to the unique answer of
M·a + h = τ + Jᵀ·λ, J·a = −γ (σ the smallest non-zero eigenvalue of
J·M⁻¹·Jᵀ). The redundant component of λ is not fixed: round-off there grows
λ by about ε/μ per iteration, which is why Pinocchio's own stopping test
(relative change of λ) may never fire and ``max_iterations`` is what ends the
loop. It changes the reported forces, not the motion. Measured
(``validation/models/parallelogram_study.py``): one iteration leaves a relative
bias of about 1.1·μ in ẍ, each further one multiplies it by about 1.3·μ
until round-off (~1e-14); μ = 0 gives NaN at 6 of 100 random states. Defaults:
μ = 1e-8 and 3 iterations (converged after 2), ẍ within 1e-14 (relative) of
the equivalent-rod model (its cost: docs/performance.md, "By module").

Coordinates: the plate state (p, φ, ṗ, ω) and the free flyer's (p, quaternion) and LOCAL twist, as
:mod:`r4pin.models.parallelogram_states` says.

Assembly. With zero rotation and zero angular velocity (the task-space
interface ``forward_dynamics(x, ẋ, τ)``) the tree is exact in closed form:
both rods of leg i are parallel to C_i − B_i and carry the equivalent rod's
universal-joint angles, which :mod:`r4pin.models.closed_loop` computes. For any
other plate state the 20 arm and rod angles are solved by Gauss–Newton on the
24 closure residuals with the plate held, and the 20 rates by least squares
on J·v = 0. A rotated plate cannot be assembled exactly: each leg's two rods
then need two different arm angles (a residual that grows linearly with the
rotation, measured in the tests); Gauss–Newton returns the least-squares
tree, and :attr:`ParallelogramTreeState.position_residual` says how far off
it is.

Stepping. :meth:`ParallelogramModel.step_6d` integrates the plate's 12-D
state (p, φ, ṗ, ω) with classical RK4 (φ̇ = J_l(φ)⁻¹·ω, exact, so it is a
plain ODE in R¹²) and rebuilds the tree from the plate at every evaluation,
so the loops are closed up to the least-squares floor of the plate's
(numerically tiny) rotation. :meth:`ParallelogramModel.step` integrates the
task-space state (x, ẋ) with the plate taken unrotated, the interface of
:class:`ClosedLoopModel` (``r4pin.simulate`` uses forward_dynamics).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from .._validate import as_points, finite_result, flag, path, real, scalar, vector, whole
from ..errors import InvalidInputError, InvalidParameterError, ModelFileError, SingularityError
from ..robot import legs
from ..robot.params import N_LEGS, R4Params, robot
from . import integrators
from .description import load_closures
from .description_parallelogram import PLATE_JOINT, SIDES, parallelogram_closures, parallelogram_urdf_string
from .loop_model import LoopClosedTree, batch_forward_dynamics, plate_state, read_urdf
from .parallelogram_states import ParallelogramSolution, ParallelogramTreeState, PlateState, left_jacobian_inverse
from .plant import python_stepper
from .tree import TREE_SIZE, TreeAssembly, r4pin_index

__all__ = [
    "ParallelogramModel",
    "PlateState",
    "ParallelogramTreeState",
    "ParallelogramSolution",
    "left_jacobian_inverse",
    "DEFAULT_MU",
    "DEFAULT_MAX_ITERATIONS",
    "DEFAULT_ACCURACY",
]

#: Proximal regularisation μ of constraintDynamics (see the module docstring).
DEFAULT_MU = 1e-8
#: Proximal iterations per call; the acceleration has converged after 2.
DEFAULT_MAX_ITERATIONS = 3
#: Largest proximal iteration cap accepted (each iteration is one KKT solve)
MAX_ITERATIONS = 10_000
#: Pinocchio's stopping threshold on the change of λ (rarely reached: see above).
DEFAULT_ACCURACY = 1e-12

_N_CLOSURES = 2 * N_LEGS
_ZERO3 = np.zeros(3)


class ParallelogramModel(LoopClosedTree):
    """Parallelogram-level rigid-body dynamics of the R4 on Pinocchio (module docstring).

    Same task-space interface as :class:`~r4pin.models.closed_loop.ClosedLoopModel`
    (``forward_dynamics(x, ẋ, τ)``, ``step``, energies), plus the 6-D plate
    state (``forward_dynamics_6d``, ``step_6d``, ``assemble_pose``).

    Args:
        params: the robot (per-leg geometric errors are built into the tree).
        gravity: include gravity (0, 0, −params.gravity).
        mu: proximal regularisation μ > 0 of the redundant KKT system
            (μ = 0 is refused: the KKT matrix is singular, NaN at some states).
        max_iterations: proximal iterations per call (≥ 1).
        accuracy: Pinocchio's stopping threshold on the proximal iterations.
        urdf, closures: optional files to load instead of generating them
            (r4pin's parallelogram naming, ``python -m r4pin.models.description_parallelogram``).
    """

    def __init__(
        self,
        params: R4Params | None = None,
        gravity: bool = True,
        mu: float = DEFAULT_MU,
        max_iterations: int = DEFAULT_MAX_ITERATIONS,
        accuracy: float = DEFAULT_ACCURACY,
        urdf: str | Path | None = None,
        closures: str | Path | None = None,
    ):
        params = R4Params() if params is None else robot(params, error=InvalidParameterError)
        gravity = flag(gravity, "gravity", error=InvalidParameterError)
        if scalar(mu) == 0.0:
            raise InvalidParameterError("mu must be a finite number > 0, got 0: the eight closures are redundant, so "
                                        "the KKT matrix is singular and mu = 0 gives NaN", "mu")
        mu = real(mu, "mu", low=0.0, low_open=True, error=InvalidParameterError)
        max_iterations = whole(max_iterations, "max_iterations", low=1, high=MAX_ITERATIONS,
                               error=InvalidParameterError)
        accuracy = real(accuracy, "accuracy", low=0.0, low_open=True, error=InvalidParameterError)
        urdf = None if urdf is None else path(urdf, "urdf", error=InvalidParameterError)
        closures = None if closures is None else path(closures, "closures", error=InvalidParameterError)
        self.mu, self.max_iterations, self.accuracy = float(mu), int(max_iterations), float(accuracy)
        if urdf is None:
            text, source = parallelogram_urdf_string(params), "generated parallelogram URDF"
        else:
            text, source = read_urdf(urdf)
        found = load_closures(closures) if closures is not None else parallelogram_closures()
        self._build(params, gravity, text, source, found, _N_CLOSURES, "the parallelogram model", _check_tree)
        m = self.model
        jid = m.getJointId
        # the 20 one-DoF joints (motors, then rods) and the r4pin-order tree coordinate each one takes
        q_index, v_index = np.full((TREE_SIZE, 2), -1), np.full((TREE_SIZE, 2), -1)
        dependent = []  # leg by leg: motor, rod a swing, tilt, rod b swing, tilt
        for i in range(N_LEGS):
            j = jid(f"leg{i}_motor")
            q_index[i, 0], v_index[i, 0] = m.idx_qs[j], m.idx_vs[j]
            dependent.append(j)
            for column, (s, _) in enumerate(SIDES):
                for kind, what in (("swing", legs.SWING), ("tilt", legs.TILT)):
                    j = jid(f"leg{i}_rod_{s}_{kind}")
                    q_index[r4pin_index(i, what), column] = m.idx_qs[j]
                    v_index[r4pin_index(i, what), column] = m.idx_vs[j]
                    dependent.append(j)
        plate = jid(PLATE_JOINT)
        self._plate_q = np.arange(m.idx_qs[plate], m.idx_qs[plate] + 7)
        self._plate_v = np.arange(m.idx_vs[plate], m.idx_vs[plate] + 6)
        q_index[12:15, 0], v_index[12:15, 0] = self._plate_q[:3], self._plate_v[:3]
        self._dep_q = np.array([m.idx_qs[j] for j in dependent])
        self._dep_v = np.array([m.idx_vs[j] for j in dependent])
        self._assembly = TreeAssembly(params, q_index, v_index)
        self._q = pin.neutral(m)
        self._v = np.zeros(m.nv)
        self._tau = np.zeros(m.nv)
        self.prox = pin.ProximalSettings(self.accuracy, self.mu, self.max_iterations)

    def __repr__(self) -> str:
        return (f"ParallelogramModel(gravity={self.gravity}, mu={self.mu:g}, "
                f"max_iterations={self.max_iterations})")

    # ------------------------------------------------------------------ assembly
    def assemble(self, x, xdot=None) -> ParallelogramTreeState:
        """The exact tree (Pinocchio order) for an unrotated plate at x moving at ẋ (closed form)."""
        x = as_points(x, 3, "x")
        xdot = np.zeros(3) if xdot is None else as_points(xdot, 3, "xdot")
        if x.shape != (3,) or xdot.shape != (3,):
            raise InvalidInputError(f"assemble takes one plate state of shape (3,), got {x.shape}, {xdot.shape}")
        q, v = self._unrotated(x, xdot, np.empty(self.model.nq), np.empty(self.model.nv))
        return ParallelogramTreeState(q, v, float(np.abs(self.closure_residual(q)).max()),
                                      float(np.linalg.norm(self.constraint_jacobian(q) @ v)), 0)

    def _unrotated(self, x, xdot, q, v):
        """The closed-form tree of an unrotated, non-turning plate at (x, ẋ), into q, v."""
        self._assembly.into(x, xdot, q, v)
        q[self._plate_q[3:]] = (0.0, 0.0, 0.0, 1.0)
        v[self._plate_v[3:]] = 0.0
        return q, v

    def assemble_pose(self, state: PlateState, tol: float = 1e-13, max_iterations: int = 20) -> ParallelogramTreeState:
        """The tree for any plate state: closed form if unrotated and not turning, else
        Gauss–Newton on the 24 closure residuals (plate held, started from the closed
        form at p; stops when no angle moves by more than ``tol`` [rad]) and
        least-squares rates. A rotated plate has no exact assembly: the result is the
        least-squares tree (see ``position_residual``)."""
        if not isinstance(state, PlateState):
            raise InvalidInputError(f"state must be a PlateState, got {type(state).__name__}")
        if state.is_translation:
            return self.assemble(state.position, state.velocity)
        return self._solve_tree(state.position, state.rotation_matrix, state.velocity, state.angular_velocity,
                                tol, max_iterations)

    def _solve_tree(self, position, rot, velocity, omega, tol: float = 1e-13,
                    max_iterations: int = 20) -> ParallelogramTreeState:
        """Gauss–Newton tree (see assemble_pose) on validated arrays: the hot path of step_6d.

        The arm and rod angles enter the residual only through the rod tips, and
        J_dep (24×20, block-diagonal by leg) has a condition number near 6 in the
        workspace, so the normal equations are safe.
        """
        q = np.empty(self.model.nq)
        self._unrotated(position, _ZERO3, q, np.empty(self.model.nv))
        q[self._plate_q[3:]] = pin.Quaternion(rot).coeffs()
        iterations = 0
        while True:
            jac = self.constraint_jacobian(q)  # leaves data.oMf at q
            r = self._residual_from_data()
            jd = jac[:, self._dep_v]
            step = np.linalg.solve(jd.T @ jd, jd.T @ r)
            q[self._dep_q] -= step
            iterations += 1
            if not np.isfinite(step).all():
                raise SingularityError(f"the tree cannot be solved for the plate at {np.asarray(position)}: "
                                       "Gauss–Newton diverged", kind="serial", measure=0.0)
            if np.max(np.abs(step)) < tol or iterations >= max_iterations:
                break
        # jac and r were taken one (tiny) step before q: r − J_dep·step is the residual at q to O(step²)
        residual = float(np.abs(r - jd @ step).max())
        v = np.empty(self.model.nv)
        v_plate = np.concatenate([rot.T @ velocity, rot.T @ omega])
        v[self._plate_v] = v_plate
        v[self._dep_v] = -np.linalg.solve(jd.T @ jd, jd.T @ (jac[:, self._plate_v] @ v_plate))
        return ParallelogramTreeState(q, v, residual, float(np.linalg.norm(jac @ v)), iterations)

    def plate_state(self, q_tree, v_tree=None) -> PlateState:
        """The plate's 6-D state read from a tree state (base frame)."""
        q_tree = as_points(q_tree, self.model.nq, "q_tree")
        qp = q_tree[self._plate_q]
        rot = pin.Quaternion(qp[6], qp[3], qp[4], qp[5]).normalized().matrix()
        if v_tree is None:
            vel = np.zeros(6)
        else:
            vel = as_points(v_tree, self.model.nv, "v_tree")[self._plate_v]
        return PlateState(qp[:3], pin.log3(rot), rot @ vel[:3], rot @ vel[3:])

    # ------------------------------------------------------------------ constraint pieces
    def _residual_from_data(self) -> np.ndarray:
        oMf = self.data.oMf
        return np.concatenate([oMf[a].translation - oMf[b].translation for a, b in self._frames])

    # ------------------------------------------------------------------ dynamics
    def forward_dynamics(self, x, xdot, tau, full_output: bool = False):
        """Plate acceleration ẍ [m/s²] under motor torques τ [N·m], the plate unrotated
        and not turning (the task-space interface of ClosedLoopModel).

        Args:
            x, xdot: (3,) plate state [m, m/s] (or a batch (..., 3)).
            tau: (4,) motor torques (or (..., 4)).
            full_output: return a :class:`ParallelogramSolution` (single state only),
                with the plate's rotation, ω and ω̇ (which the parallelograms keep at 0).
        """
        x, xdot, tau = plate_state(x, xdot, tau)
        if x.ndim > 1:
            return batch_forward_dynamics(self, x, xdot, tau, full_output)
        if not full_output:
            return self._xddot(x, xdot, tau)
        return self.solve(self.assemble(x, xdot), tau)

    def _xddot(self, x, xdot, tau) -> np.ndarray:
        """ẍ for one validated, unrotated state: the hot path (closed-form tree)."""
        q, v, tau_tree = self._q, self._v, self._tau
        self._unrotated(x, xdot, q, v)
        tau_tree[self._motor] = tau
        a = pin.constraintDynamics(self.model, self.data, q, v, tau_tree, self._cmodels, self._cdatas, self.prox)
        xddot = np.array(a[self._plate_v[:3]])  # R = I, ω = 0: the LOCAL acceleration is p̈
        if not np.isfinite(xddot).all():
            # an overflow if the same state at rest and without torque is fine, else a singular KKT system
            self._unrotated(x, np.zeros(3), q, v)
            tau_tree[:] = 0.0
            rest = pin.constraintDynamics(self.model, self.data, q, v, tau_tree, self._cmodels, self._cdatas,
                                          self.prox)
            if np.isfinite(np.asarray(rest)[self._plate_v[:3]]).all():
                finite_result(xddot, "the plate acceleration ẍ", xdot=xdot, tau=tau)
            _check_finite(xddot, x)
        return xddot

    def forward_dynamics_6d(self, state: PlateState, tau, full_output: bool = False):
        """(p̈, ω̇) (6,) [m/s², rad/s²], base frame, for any plate state under torques τ.

        The tree is rebuilt from the plate (:meth:`assemble_pose`); with
        ``full_output`` a :class:`ParallelogramSolution` is returned.
        """
        tau = as_points(tau, N_LEGS, "tau")
        if tau.shape != (N_LEGS,):
            raise InvalidInputError(f"tau must have shape (4,), got {tau.shape}")
        sol = self.solve(self.assemble_pose(state), tau, full=full_output)
        if full_output:
            return sol
        return np.concatenate(sol)

    @property
    def plate_q_index(self) -> np.ndarray:
        """(7,) positions of the plate's free-flyer coordinates (position, quaternion xyzw) in the tree's q."""
        return self._plate_q.copy()

    def solve(self, tree: ParallelogramTreeState, tau, full: bool = True):
        """One proximal constraint-dynamics solve at a given tree state under motor torques τ (4,):
        a :class:`ParallelogramSolution`, or (p̈, ω̇) when ``full`` is False (base frame)."""
        tau = as_points(tau, N_LEGS, "tau")
        m = self.model
        tau_tree = np.zeros(m.nv)
        tau_tree[self._motor] = tau
        a = np.array(pin.constraintDynamics(m, self.data, tree.q, tree.v, tau_tree, self._cmodels, self._cdatas,
                                            self.prox))
        iterations = int(self.prox.iter)
        qp, vp, ap = tree.q[self._plate_q], tree.v[self._plate_v], a[self._plate_v]
        rot = pin.Quaternion(qp[6], qp[3], qp[4], qp[5]).normalized().matrix()
        xddot = rot @ (ap[:3] + np.cross(vp[3:], vp[:3]))
        omega_dot = rot @ ap[3:]
        _check_finite(np.concatenate([xddot, omega_dot]), qp[:3])
        if not full:
            return xddot, omega_dot
        forces_local = [np.array(cd.contact_force.linear) for cd in self._cdatas]
        pin.forwardKinematics(m, self.data, tree.q)
        forces = np.array([(self.data.oMi[cm.joint1_id] * cm.joint1_placement).rotation @ f
                           for cm, f in zip(self._cmodels, forces_local, strict=True)])
        residual = np.linalg.norm(self.constraint_jacobian(tree.q) @ a + self.constraint_drift(tree.q, tree.v))
        return ParallelogramSolution(xddot, pin.log3(rot), rot, rot @ vp[3:], omega_dot, tree, a, forces,
                                     float(residual), iterations)

    # ------------------------------------------------------------------ energy (kinetic, potential: LoopClosedTree)
    def energy_6d(self, state: PlateState) -> tuple[float, float]:
        """(kinetic, potential) energy [J] of the tree rebuilt from a 6-D plate state."""
        tree = self.assemble_pose(state)
        return self._energies(tree.q, tree.v)

    # ------------------------------------------------------------------ stepping
    def fast_stepper(self, h: float, substeps: int):
        """RK4 around the closed-form tree and one proximal constraint-dynamics solve per stage,
        the plate taken unrotated (r4pin.models.plant); None in a subclass that overrides the physics."""
        if not self._fast_path_allowed():
            return None
        return python_stepper(self._xddot, h, substeps)

    def step_6d(self, state: PlateState, tau, dt: float) -> PlateState:
        """One classical RK4 step of the plate's 12-D state (p, φ, ṗ, ω) under a held τ.

        φ̇ = J_l(φ)⁻¹·ω; every evaluation rebuilds the tree from the plate, so
        nothing but the plate is integrated and the loops cannot drift apart.
        """
        if not isinstance(state, PlateState):
            raise InvalidInputError(f"state must be a PlateState, got {type(state).__name__}")
        tau = vector(tau, N_LEGS, "tau")
        dt = real(dt, "dt", low=0.0, low_open=True, unit="s")

        def rates(y):
            rot = pin.exp3(y[3:6])
            if y[3:6].any() or y[9:12].any():
                tree = self._solve_tree(y[0:3], rot, y[6:9], y[9:12])
            else:
                tree = self.assemble(y[0:3], y[6:9])
            xddot, omega_dot = self.solve(tree, tau, full=False)
            return np.concatenate([y[6:9], left_jacobian_inverse(y[3:6]) @ y[9:12], xddot, omega_dot])

        return PlateState.from_vector(integrators.rk4_step(rates, state.as_vector(), dt))


def _check_finite(values: np.ndarray, x) -> None:
    if not np.isfinite(values).all():
        raise SingularityError(
            f"constraint dynamics returned a non-finite acceleration at x = {np.asarray(x)}: "
            "the regularised KKT system failed there (raise mu?)", kind="parallel", measure=0.0)


def _check_tree(model: pin.Model, source: str) -> None:
    if not model.existJointName(PLATE_JOINT) or model.nvs[model.getJointId(PLATE_JOINT)] != 6:
        raise ModelFileError(f"{source}: the plate needs a floating joint named {PLATE_JOINT!r}")
    for i in range(N_LEGS):
        names = [f"leg{i}_motor"] + [f"leg{i}_rod_{s}_{k}" for s, _ in SIDES for k in ("swing", "tilt")]
        for name in names:
            if not model.existJointName(name) or model.nvs[model.getJointId(name)] != 1:
                raise ModelFileError(f"{source}: no one-DoF joint named {name!r}")
    if model.nv != 26:
        raise ModelFileError(f"{source}: expected 26 tree DoF (4 motors, 16 rod angles, 6 plate), got {model.nv}")
