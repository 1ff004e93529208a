"""The full rigid-body model of the R4: a URDF tree whose four loops Pinocchio
closes with its constraint dynamics (docs/model.md §2, "full rigid-body model").

Assumptions (not in the paper; docs/model.md §2): the arm is a uniform rod (inertia
Iarm about the actuator axis, mass 3·Iarm/li² at li/2 for gravity); the rotor
inertia Iact is the motor joint's armature; each parallelogram is one thin
uniform rod of mass Mforearm from B_i to C_i with no inertia about its axis,
hung on a spin-free universal joint; the plate (mass Mtp) only translates;
gravity (0, 0, −9.81) m/s² on by default; friction at the motor joints
optional (off by default).

Coordinates. The tree has 15 joints: four motors q, four universal joints
(two angles each) and the plate's three prismatic joints, whose values are
the plate position x. The mechanism has 3 DoF; x is its independent
coordinate. Every function takes the plate state (x, ẋ), builds the unique
consistent ("assembled") tree state from it in closed form, and works there;
the simulation integrates (x, ẋ), so the loops stay closed to round-off at
every step, however long the run.

Dynamics. With tree mass matrix M_t (armature included), the stacked
constraint Jacobian J (12×15, J·v = 0) and its drift γ (J·a + γ = 0),
Pinocchio's ``constraintDynamics`` solves the KKT system

    M_t·a + h(q, v) = τ_t + Jᵀ·λ,     J·a = −γ

for the tree accelerations a; ẍ is a's plate part. The reduced task-space
equation, with v = S(x)·ẋ (S: 15×3 basis of ker J whose plate rows are I₃,
motor rows Jm) is

    M(x)·ẍ + c(x, ẋ) + g(x) = Jmᵀ·τ,  M = Sᵀ·M_t·S, c + g = Sᵀ·h(q, v, Ṡ·ẋ),

the counterpart of the simplified model's Mtot·I + Jmᵀ·Itot·Jm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from . import _kernels
from ._fastkin import rk4_floats
from ._validate import as_points, same_batch
from .description import Closure, default_closures, load_closures, tree_configuration_names, urdf_string
from .errors import InvalidInputError, InvalidParameterError, ModelFileError, SingularityError
from .kinematics import (
    SERIAL_SINGULARITY_TOLERANCE,
    inverse_jacobian,
    inverse_kinematics,
    leg_geometry,
    null_space,
    pseudo_inverse,
)
from .params import N_LEGS, R4Params
from .simplified import TaskSpaceTerms

__all__ = [
    "ClosedLoopModel",
    "Friction",
    "TreeState",
    "ConstraintDynamicsSolution",
    "assemble_tree",
]

_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Friction:
    """Friction at the four motor joints: τ_f = b·q̇ + τ_c·tanh(q̇/ω_c).

    Attributes:
        viscous: b [N·m·s/rad], one value or four.
        coulomb: τ_c [N·m], one value or four.
        coulomb_velocity: ω_c [rad/s], the tanh smoothing of the Coulomb
            term (a regularised sign, so the dynamics stay smooth).
    """

    viscous: float | tuple[float, ...] = 0.0
    coulomb: float | tuple[float, ...] = 0.0
    coulomb_velocity: float = 1e-3

    def __post_init__(self):
        for name in ("viscous", "coulomb"):
            v = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (N_LEGS,))
            if not np.all(np.isfinite(v)) or np.any(v < 0):
                raise InvalidParameterError(f"friction {name} must be finite and >= 0, got {v}", name)
        if not (np.isfinite(self.coulomb_velocity) and self.coulomb_velocity > 0):
            raise InvalidParameterError("coulomb_velocity must be > 0 [rad/s]", "coulomb_velocity")

    def torque(self, qdot: np.ndarray) -> np.ndarray:
        """Friction torque τ_f(q̇) [N·m] opposing the motor, shape like q̇ (..., 4)."""
        b = np.asarray(self.viscous, dtype=float)
        c = np.asarray(self.coulomb, dtype=float)
        return b * qdot + c * np.tanh(qdot / self.coulomb_velocity)


@dataclass(frozen=True)
class TreeState:
    """An assembled tree state in Pinocchio's joint order.

    Attributes:
        q: (15,) joint positions [rad, m]; v: (15,) joint velocities [rad/s, m/s].
    """

    q: np.ndarray
    v: np.ndarray


@dataclass(frozen=True)
class ConstraintDynamicsSolution:
    """Everything one constraint-dynamics solve produced.

    Attributes:
        xddot: (3,) plate acceleration [m/s²].
        tree: the assembled tree state (q, v).
        tree_acceleration: (15,) joint accelerations a, Pinocchio order.
        constraint_forces: (4, 3) force of each closure, in its contact frame [N].
        constraint_residual: ‖J·a + γ‖ [m/s²], the acceleration-level closure error.
    """

    xddot: np.ndarray
    tree: TreeState
    tree_acceleration: np.ndarray
    constraint_forces: np.ndarray
    constraint_residual: float


def _rod_angles(params: R4Params, x: np.ndarray, q: np.ndarray, xdot=None, qdot=None):
    """Universal-joint angles (swing θ1, tilt θ2) of each forearm, and their rates.

    The forearm of leg i points along d_i = (C_i − B_i)/Li. In the arm frame
    R_i = Rz(α_i)·Ry(q_i), its direction is Ry(θ1)·Rx(θ2)·(0, 0, −1)
    = (−cos θ2·sin θ1, sin θ2, −cos θ2·cos θ1).
    """
    g = leg_geometry(params)
    cq, sq = np.cos(q), np.sin(q)
    li = g.arm_lengths
    arm = li[:, None] * (cq[:, None] * g.u - sq[:, None] * _Z)
    d = (x + g.plate_offsets - g.shoulders - arm) / g.forearm_lengths[:, None]
    du, dt, dz = np.einsum("ij,ij->i", d, g.u), np.einsum("ij,ij->i", d, g.t), d[:, 2]
    # Ry(q)ᵀ applied to the leg-frame components (u, t, z)
    lx, ly, lz = cq * du - sq * dz, dt, sq * du + cq * dz
    theta1 = np.arctan2(-lx, -lz)
    theta2 = np.arcsin(np.clip(ly, -1.0, 1.0))
    if xdot is None:
        return theta1, theta2, None, None
    s = li[:, None] * (-sq[:, None] * g.u - cq[:, None] * _Z)  # ∂B/∂q
    dd = (xdot - s * qdot[:, None]) / g.forearm_lengths[:, None]
    ddu, ddt, ddz = np.einsum("ij,ij->i", dd, g.u), np.einsum("ij,ij->i", dd, g.t), dd[:, 2]
    # d/dt (Ry(q)ᵀ·d) = Ry(q)ᵀ·ḋ − ω × (Ry(q)ᵀ·d), ω = (0, q̇, 0) in the arm frame
    lxd = cq * ddu - sq * ddz - qdot * lz
    lyd = ddt
    lzd = sq * ddu + cq * ddz + qdot * lx
    theta1_dot = (lz * lxd - lx * lzd) / (lx * lx + lz * lz)
    theta2_dot = lyd / np.cos(theta2)
    return theta1, theta2, theta1_dot, theta2_dot


def assemble_tree(params: R4Params, x, xdot=None):
    """Consistent tree coordinates for plate position x (and velocity ẋ).

    Returns q_tree (15,) in r4pin's order (motors 0–3, then (swing, tilt) of
    legs 0–3, then plate x, y, z; see ``description.tree_configuration_names``),
    or (q_tree, v_tree) when ``xdot`` is given.
    """
    x = as_points(x, 3, "x")
    if x.ndim != 1:
        raise InvalidInputError(f"assemble_tree takes one plate position of shape (3,), got {x.shape}")
    q = inverse_kinematics(x, params)
    if xdot is None:
        t1, t2, _, _ = _rod_angles(params, x, q)
        return np.concatenate([q, np.column_stack([t1, t2]).ravel(), x])
    xdot = as_points(xdot, 3, "xdot")
    qdot = inverse_jacobian(x, params, q=q) @ xdot
    t1, t2, t1d, t2d = _rod_angles(params, x, q, xdot, qdot)
    q_tree = np.concatenate([q, np.column_stack([t1, t2]).ravel(), x])
    v_tree = np.concatenate([qdot, np.column_stack([t1d, t2d]).ravel(), xdot])
    return q_tree, v_tree


class _ScalarLegs:
    """Single-state assembly in scalar arithmetic: the 10 kHz hot path.

    Does what :func:`assemble_tree` does for one state, with plain floats
    (a 4-leg problem is far too small for numpy to pay off); the tests check
    the two against each other. Unreachable or singular states are handed to
    the validated functions, which raise the typed errors.
    """

    def __init__(self, params: R4Params):
        g = leg_geometry(params)
        self.params = params
        self.legs = [
            (float(g.u[i, 0]), float(g.u[i, 1]), float(g.t[i, 0]), float(g.t[i, 1]),
             float(g.plate_offsets[i, 0] - g.shoulders[i, 0]), float(g.plate_offsets[i, 1] - g.shoulders[i, 1]),
             float(g.plate_offsets[i, 2] - g.shoulders[i, 2]), float(g.arm_lengths[i]), float(g.forearm_lengths[i]))
            for i in range(N_LEGS)
        ]
        # for leg_major (compiled, r4pin._kernels): the legs plus the constant subexpressions of
        # __call__, evaluated as written there (li·li, Li·Li, 2·li, tol·li·Li), so the results
        # are the same bits
        self.hot = np.array([leg + (leg[7] * leg[7], leg[8] * leg[8], 2.0 * leg[7],
                                    SERIAL_SINGULARITY_TOLERANCE * leg[7] * leg[8]) for leg in self.legs])

    def __call__(self, x, xdot):
        """(q_r, v_r): tree coordinates and rates in r4pin order, as lists of 15 floats."""
        x0, x1, x2 = float(x[0]), float(x[1]), float(x[2])
        v0, v1, v2 = float(xdot[0]), float(xdot[1]), float(xdot[2])
        motors, rates, elbows, elbow_rates = [], [], [], []
        for ux, uy, tx, ty, ox, oy, oz, li, Li in self.legs:
            px, py, pz = x0 + ox, x1 + oy, x2 + oz
            a = px * ux + py * uy
            b = px * tx + py * ty
            rr = a * a + pz * pz
            ratio = (rr + b * b + li * li - Li * Li) / (2.0 * li * math.sqrt(rr)) if rr > 0 else 2.0
            if not -1.0 <= ratio <= 1.0:
                inverse_kinematics(np.array([x0, x1, x2]), self.params)  # raises UnreachableError
                raise InvalidInputError(f"x = {(x0, x1, x2)} is not reachable")  # pragma: no cover
            q = -math.atan2(pz, a) - math.acos(ratio)
            cq, sq = math.cos(q), math.sin(q)
            # d = C − B, s = ∂B/∂q
            dx, dy, dz = px - li * cq * ux, py - li * cq * uy, pz + li * sq
            sx, sy, sz = -li * sq * ux, -li * sq * uy, -li * cq
            ds = dx * sx + dy * sy + dz * sz
            if abs(ds) < SERIAL_SINGULARITY_TOLERANCE * li * Li:
                inverse_jacobian(np.array([x0, x1, x2]), self.params)  # raises SingularityError
            qd = (dx * v0 + dy * v1 + dz * v2) / ds
            # forearm direction in the arm frame Ry(q)ᵀ·Rz(α)ᵀ·d/Li
            du, dt, dzz = (dx * ux + dy * uy) / Li, (dx * tx + dy * ty) / Li, dz / Li
            lx, ly, lz = cq * du - sq * dzz, dt, sq * du + cq * dzz
            t2 = math.asin(max(-1.0, min(1.0, ly)))
            ex, ey, ez = (v0 - sx * qd) / Li, (v1 - sy * qd) / Li, (v2 - sz * qd) / Li
            ddu, ddt, ddz = ex * ux + ey * uy, ex * tx + ey * ty, ez
            lxd = cq * ddu - sq * ddz - qd * lz
            lzd = sq * ddu + cq * ddz + qd * lx
            motors.append(q)
            rates.append(qd)
            elbows += (math.atan2(-lx, -lz), t2)
            elbow_rates += ((lz * lxd - lx * lzd) / (lx * lx + lz * lz), ddt / math.cos(t2))
        return motors + elbows + [x0, x1, x2], rates + elbow_rates + [v0, v1, v2]

    def leg_major(self, x, xdot):
        """What :meth:`__call__` returns, in leg-major order: (motor, swing, tilt) of legs
        0–3, then the plate x, y, z (Pinocchio's order for r4pin's own URDF).

        The same floating-point operations as :meth:`__call__` (bit-identical
        results), compiled (:func:`r4pin._kernels.assemble_leg_major`): the
        closed-loop plant's hot path, four times per RK4 step, writes straight
        into Pinocchio's input arrays through :meth:`assemble_into`.
        """
        q, v = np.empty(15), np.empty(15)
        self.assemble_into(tuple(map(float, x)), tuple(map(float, xdot)), q, v)
        return q.tolist(), v.tolist()

    def assemble_into(self, x, xdot, q_out: np.ndarray, v_out: np.ndarray) -> None:
        """:meth:`leg_major` written into ``q_out`` and ``v_out`` (15,); x, xdot: 3-tuples of floats."""
        if _kernels.assemble_leg_major(self.hot, x, xdot, q_out, v_out) != _kernels.OK:
            self(x, xdot)  # raises the typed error
            raise SingularityError(f"the tree cannot be assembled at x = {tuple(x)}",  # pragma: no cover
                                   kind="serial", measure=0.0)


class ClosedLoopModel:
    """Full closed-loop rigid-body dynamics of the R4 on Pinocchio.

    Same task-space interface as :class:`r4pin.SimplifiedModel`
    (``forward_dynamics``, ``inverse_dynamics``, ``task_space_terms``,
    ``mass_matrix``); see the module docstring for the equations.

    Args:
        params: the robot (its per-leg geometric errors, if any, are built
            into the tree).
        gravity: include gravity (0, 0, −params.gravity).
        friction: optional :class:`Friction` at the motor joints.
        forearm: ``"rod"`` (uniform thin rods, the default) or ``"dumbbell"``
            (Mforearm/2 at each end: the paper's mass split made exact).
        urdf: optional path of a URDF to load instead of generating one (it
            must follow r4pin's joint and frame naming, ``r4pin urdf``).
        closures: optional path of a closures TOML (default: the four
            ``leg{i}_forearm_tip`` ↔ ``leg{i}_plate_anchor`` pairs).
    """

    def __init__(
        self,
        params: R4Params | None = None,
        gravity: bool = True,
        friction: Friction | None = None,
        forearm: str = "rod",
        urdf: str | Path | None = None,
        closures: str | Path | None = None,
    ):
        self.params = params if params is not None else R4Params()
        self.gravity = bool(gravity)
        if friction is not None and not isinstance(friction, Friction):
            raise InvalidParameterError(f"friction must be a Friction or None, got {friction!r}", "friction")
        self.friction = friction
        self.forearm = forearm
        text, source = read_urdf(urdf) if urdf is not None else (urdf_string(self.params, forearm), "generated URDF")
        self._closures = load_closures(closures) if closures is not None else default_closures()
        self.model = _build_model(text, source)
        self.model.gravity.linear[:] = (0.0, 0.0, -self.params.gravity if self.gravity else 0.0)
        names = tree_configuration_names()
        self._idx = np.array([self.model.idx_vs[self.model.getJointId(n)] for n in names])
        self._motor = self._idx[:N_LEGS]
        self._plate = self._idx[-3:]
        self._dependent = self._idx[:-3]
        self.model.armature[self._motor] = self.params.actuator_inertia
        self.data = self.model.createData()
        self._cmodels, self._frames = point_closures(self.model, self._closures, source)
        self._cdatas = pin.StdVec_RigidConstraintData()
        for cm in self._cmodels:
            self._cdatas.append(cm.createData())
        pin.initConstraintDynamics(self.model, self.data, self._cmodels, self._cdatas)
        self._scalar = _ScalarLegs(self.params)
        self._q = np.zeros(self.model.nq)
        self._v = np.zeros(self.model.nv)
        self._tau = np.zeros(self.model.nv)
        self._q_hot = np.zeros(self.model.nq)  # the float hot paths' tree state (_assemble_floats)
        self._v_hot = np.zeros(self.model.nv)
        # step_floats' work array (r4pin._kernels.RK4_WORK) and the tree q, v it holds (views)
        self._rk4_work = np.zeros(_kernels.RK4_WORK)
        self._rk4_q, self._rk4_v = self._rk4_work[0:15], self._rk4_work[15:30]
        # r4pin-order position of each Pinocchio coordinate, for the float hot path
        self._to_pin = [int(k) for k in np.argsort(self._idx)]
        self._motor_list = [int(k) for k in self._motor]
        self._plate_list = [int(k) for k in self._plate]
        # Pinocchio's order is leg-major (r4pin's own URDF): the assembly can write it directly
        self._leg_major = self._to_pin == [*(k for i in range(N_LEGS) for k in (i, 4 + 2 * i, 5 + 2 * i)), 12, 13, 14]
        #: Proximal settings for constraintDynamics: the closures are not
        #: redundant, so mu = 0 and one iteration solve the KKT system exactly.
        self.prox = pin.ProximalSettings(1e-12, 0.0, 1)
        # for point_terms: the KKT factorisation constraintDynamics leaves in data (a reference,
        # updated by every call), and unit loads on the plate's three joints (constraint rows first)
        self._chol = self.data.constraint_chol
        n_c = sum(cm.residualSize() for cm in self._cmodels)
        self._plate_rhs = np.zeros((n_c + self.model.nv, 3))
        for j, k in enumerate(self._plate_list):
            self._plate_rhs[n_c + k, j] = 1.0
        self._plate_rows = [n_c + k for k in self._plate_list]
        self._zero_tau = np.zeros(self.model.nv)

    def __repr__(self) -> str:
        fr = "none" if self.friction is None else repr(self.friction)
        return f"ClosedLoopModel(gravity={self.gravity}, friction={fr}, forearm={self.forearm!r})"

    # ------------------------------------------------------------------ assembly
    def assemble(self, x, xdot=None) -> TreeState:
        """The exact consistent tree state (Pinocchio order) for plate state (x, ẋ)."""
        x = as_points(x, 3, "x")
        xdot = np.zeros(3) if xdot is None else as_points(xdot, 3, "xdot")
        q_r, v_r = assemble_tree(self.params, x, xdot)
        q = np.empty(self.model.nq)
        v = np.empty(self.model.nv)
        q[self._idx] = q_r
        v[self._idx] = v_r
        return TreeState(q, v)

    def nearest_assembled(self, q_tree, v_tree=None, tol: float = 1e-13, max_iterations: int = 50):
        """The assembled state nearest to an arbitrary tree state.

        Position: the plate position x minimising ‖q_tree − assemble(x)‖
        (Gauss–Newton, started from the tree's plate joints). Velocity: the
        consistent velocity S·ẋ nearest to v_tree in the kinetic-energy
        metric, ẋ = (SᵀM_tS)⁻¹·SᵀM_t·v_tree (it keeps the generalised momentum
        along the mechanism's motions).

        Returns (x, ẋ) (ẋ = 0 if v_tree is None).
        """
        q_tree = as_points(q_tree, self.model.nq, "q_tree")
        x = q_tree[self._plate].copy()
        for _ in range(max_iterations):
            q_a = self.assemble(x).q
            s = self._velocity_basis(q_a)
            step = np.linalg.lstsq(s, q_tree - q_a, rcond=None)[0]
            x = x + step
            if np.max(np.abs(step)) < tol:
                break
        if v_tree is None:
            return x, np.zeros(3)
        v_tree = as_points(v_tree, self.model.nv, "v_tree")
        q_a = self.assemble(x).q
        s = self._velocity_basis(q_a)
        m = self._tree_mass(q_a)
        xdot = np.linalg.solve(s.T @ m @ s, s.T @ m @ v_tree)
        return x, xdot

    # ------------------------------------------------------------------ constraint pieces
    def closure_residual(self, q_tree) -> np.ndarray:
        """Position mismatch of each loop, tip − anchor in the base frame [m], (4, 3)."""
        q_tree = as_points(q_tree, self.model.nq, "q_tree")
        pin.framesForwardKinematics(self.model, self.data, q_tree)
        return np.array([self.data.oMf[a].translation - self.data.oMf[b].translation for a, b in self._frames])

    def constraint_jacobian(self, q_tree) -> np.ndarray:
        """J (12×15): d/dt (tip_i − anchor_i) = J·v, base-frame components."""
        return closure_jacobian(self.model, self.data, self._frames, q_tree)

    def constraint_drift(self, q_tree, v_tree) -> np.ndarray:
        """γ (12,): the closures' relative acceleration at zero joint acceleration (J·a + γ = 0)."""
        return closure_drift(self.model, self.data, self._frames, q_tree, v_tree)

    def _tree_mass(self, q_tree) -> np.ndarray:
        m = pin.crba(self.model, self.data, q_tree)
        return np.triu(m) + np.triu(m, 1).T

    def _velocity_basis(self, q_tree, jac=None) -> np.ndarray:
        """S (15×3): v = S·ẋ spans the closures' velocity null space, plate rows I₃."""
        jac = self.constraint_jacobian(q_tree) if jac is None else jac
        s = np.zeros((self.model.nv, 3))
        s[self._plate] = np.eye(3)
        s[self._dependent] = -np.linalg.solve(jac[:, self._dependent], jac[:, self._plate])
        return s

    # ------------------------------------------------------------------ dynamics
    def _tree_torque(self, tau: np.ndarray, v_tree: np.ndarray) -> np.ndarray:
        tau_tree = np.zeros(self.model.nv)
        motor = tau if self.friction is None else tau - self.friction.torque(v_tree[self._motor])
        tau_tree[self._motor] = motor
        return tau_tree

    def forward_dynamics(self, x, xdot, tau, full_output: bool = False):
        """Plate acceleration ẍ [m/s²] under motor torques τ [N·m], through
        Pinocchio's constraint dynamics (KKT, exact for these non-redundant loops).

        Args:
            x, xdot: (3,) plate state [m, m/s] (or a batch (..., 3)).
            tau: (4,) motor torques (or (..., 4)).
            full_output: also return the tree accelerations, the constraint
                forces and the closure residual (single state only).

        Returns:
            ẍ (..., 3), or a :class:`ConstraintDynamicsSolution`.
        """
        x, xdot, tau = _state(x, xdot, tau)
        if x.ndim > 1:
            return _batch_forward_dynamics(self, x, xdot, tau, full_output)
        if not full_output:
            return self._xddot(x, xdot, tau)
        tree = self.assemble(x, xdot)
        a = pin.constraintDynamics(self.model, self.data, tree.q, tree.v, self._tree_torque(tau, tree.v),
                                   self._cmodels, self._cdatas, self.prox)
        xddot = np.array(a[self._plate])
        self._check_finite(xddot, x)
        a = np.array(a)
        forces = np.array([np.array(cd.contact_force.linear) for cd in self._cdatas])
        residual = np.linalg.norm(self.constraint_jacobian(tree.q) @ a + self.constraint_drift(tree.q, tree.v))
        return ConstraintDynamicsSolution(xddot, tree, a, forces, float(residual))

    def acceleration(self, x, xdot, tau) -> tuple[float, float, float]:
        """ẍ for one state given as float sequences, returned as floats: the
        simulation's hot path (no validation, no numpy arithmetic). Same
        result as :meth:`forward_dynamics`."""
        q, v = self._assemble_floats(x, xdot)
        tau_tree = self._tau
        m0, m1, m2, m3 = self._motor_list
        if self.friction is None:
            tau_tree[m0], tau_tree[m1], tau_tree[m2], tau_tree[m3] = tau[0], tau[1], tau[2], tau[3]
        else:
            tau_tree[self._motor] = np.asarray(tau, dtype=float) - self.friction.torque(v[self._motor])
        a = pin.constraintDynamics(self.model, self.data, q, v, tau_tree, self._cmodels, self._cdatas,
                                   self.prox).tolist()
        p0, p1, p2 = self._plate_list
        ax, ay, az = a[p0], a[p1], a[p2]
        if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(az)):
            self._check_finite(np.array([ax, ay, az]), x)
        return ax, ay, az

    def _assemble_floats(self, x, xdot) -> tuple[np.ndarray, np.ndarray]:
        """Tree q, v (Pinocchio's order) at a plate state given as float sequences, in the
        model's own work arrays (overwritten by the next call)."""
        q, v = self._q_hot, self._v_hot
        if self._leg_major:
            self._scalar.assemble_into(tuple(x), tuple(xdot), q, v)
        else:
            q_r, v_r = self._scalar(x, xdot)
            order = self._to_pin
            q[:] = [q_r[k] for k in order]
            v[:] = [v_r[k] for k in order]
        return q, v

    def _xddot(self, x, xdot, tau) -> np.ndarray:
        """ẍ for one already-validated state: the hot path of the simulation."""
        q_r, v_r = self._scalar(x, xdot)
        q, v, tau_tree = self._q, self._v, self._tau
        q[self._idx] = q_r
        v[self._idx] = v_r
        if self.friction is None:
            tau_tree[self._motor] = tau
        else:
            tau_tree[self._motor] = tau - self.friction.torque(v[self._motor])
        a = pin.constraintDynamics(self.model, self.data, q, v, tau_tree, self._cmodels, self._cdatas, self.prox)
        xddot = a[self._plate]
        self._check_finite(xddot, x)
        return xddot

    @staticmethod
    def _check_finite(xddot: np.ndarray, x) -> None:
        if not np.isfinite(xddot).all():
            raise SingularityError(
                f"constraint dynamics returned a non-finite acceleration at x = {np.asarray(x)}: "
                "the KKT system is singular there", kind="parallel", measure=0.0)

    def task_space_terms(self, x, xdot) -> TaskSpaceTerms:
        """M(x) (3×3), c(x, ẋ), g(x) and Jm of M·ẍ + c + g = Jmᵀ·τ (friction excluded)."""
        x, xdot, _ = _state(x, xdot, None)
        if x.ndim > 1:
            parts = [self.task_space_terms(a, b) for a, b in zip(x.reshape(-1, 3), xdot.reshape(-1, 3), strict=True)]
            lead = x.shape[:-1]
            return TaskSpaceTerms(*(np.array([getattr(p, f) for p in parts]).reshape(lead + getattr(parts[0], f).shape)
                                    for f in ("mass", "bias", "gravity", "jm")))
        tree = self.assemble(x, xdot)
        jac = self.constraint_jacobian(tree.q)
        s = self._velocity_basis(tree.q, jac)
        gamma = self.constraint_drift(tree.q, tree.v)
        a0 = np.zeros(self.model.nv)  # Ṡ·ẋ: the tree acceleration at ẍ = 0
        a0[self._dependent] = -np.linalg.solve(jac[:, self._dependent], gamma)
        m_t = self._tree_mass(tree.q)
        h = pin.rnea(self.model, self.data, tree.q, tree.v, a0)  # M_t·a0 + C·v + g_t
        g_t = pin.computeGeneralizedGravity(self.model, self.data, tree.q)
        gravity = s.T @ g_t
        bias = s.T @ h - gravity
        return TaskSpaceTerms(s.T @ m_t @ s, bias, gravity, s[self._motor].copy())

    def point_terms(self, x, xdot) -> tuple[tuple[float, ...], tuple[float, float, float]]:
        """M(x) and c(x, ẋ) + g(x) for one state given as float sequences, returned as
        floats: the hot path of :meth:`task_space_terms` (computed torque at 10 kHz; no
        validation, friction excluded as there).

        One constraint-dynamics solve at zero torque gives the free plate
        acceleration ẍ₀ = −M⁻¹·(c + g); the KKT factorisation it leaves in
        ``data`` then gives M⁻¹, the plate block of the constrained inverse
        inertia (the plate response to unit forces on its joints), so
        M = (M⁻¹)⁻¹ and c + g = −M·ẍ₀. Same quantities as
        :meth:`task_space_terms` to round-off (the tests check 1e-12).

        Returns:
            (M as the 6 numbers (a, b, c, d, e, f) of [[a b c] [b d e] [c e f]] [kg],
            c + g (3,) [N]).
        """
        q, v = self._assemble_floats(x, xdot)
        a = pin.constraintDynamics(self.model, self.data, q, v, self._zero_tau, self._cmodels, self._cdatas,
                                   self.prox).tolist()
        p0, p1, p2 = self._plate_list
        a0, a1, a2 = a[p0], a[p1], a[p2]
        sol = self._chol.solve(self._plate_rhs)
        r0, r1, r2 = self._plate_rows
        (i0, i1, i2), (_, i3, i4), (_, _, i5) = sol[r0].tolist(), sol[r1].tolist(), sol[r2].tolist()
        # M = (M⁻¹)⁻¹, adjugate over determinant (M⁻¹ is symmetric positive definite)
        A11 = i3 * i5 - i4 * i4
        A12 = i2 * i4 - i1 * i5
        A13 = i1 * i4 - i2 * i3
        det = i0 * A11 + i1 * A12 + i2 * A13
        if not (det > 0.0 and math.isfinite(a0 + a1 + a2)):
            self._check_finite(np.array([math.nan]), x)
        r = 1.0 / det
        m = (A11 * r, A12 * r, A13 * r, (i0 * i5 - i2 * i2) * r, (i1 * i2 - i0 * i4) * r, (i0 * i3 - i1 * i1) * r)
        ma, mb, mc, md, me, mf = m
        return m, (-(ma * a0 + mb * a1 + mc * a2), -(mb * a0 + md * a1 + me * a2), -(mc * a0 + me * a1 + mf * a2))

    def mass_matrix(self, x) -> np.ndarray:
        """Cartesian mass matrix M(x) = SᵀM_tS [kg], (3, 3) (or (..., 3, 3))."""
        x = as_points(x, 3, "x")
        return self.task_space_terms(x, np.zeros_like(x)).mass

    def inverse_dynamics(self, x, xdot, xddot, preload: float = 0.0) -> np.ndarray:
        """Motor torques τ [N·m] (4,) that produce ẍ: the minimum-norm solution
        τ = Hᵀ·(M·ẍ + c + g), plus ``preload`` [N·m] along the unit null vector
        of Jmᵀ (an internal, antagonistic load that moves nothing; leg 0's
        component positive), plus the friction torque if friction is on."""
        x, xdot, _ = _state(x, xdot, None)
        xddot = as_points(xddot, 3, "xddot")
        same_batch(x, xddot, "x and xddot")
        if not np.isfinite(preload):
            raise InvalidInputError(f"preload must be finite, got {preload!r}")
        if x.ndim > 1:
            flat = [self.inverse_dynamics(a, b, c, preload) for a, b, c in
                    zip(x.reshape(-1, 3), xdot.reshape(-1, 3), xddot.reshape(-1, 3), strict=True)]
            return np.array(flat).reshape(x.shape[:-1] + (N_LEGS,))
        terms = self.task_space_terms(x, xdot)
        f = terms.mass @ xddot + terms.bias + terms.gravity
        tau = pseudo_inverse(terms.jm).T @ f
        if preload:
            tau = tau + preload * null_space(terms.jm)
        if self.friction is not None:
            tau = tau + self.friction.torque(terms.jm @ xdot)
        return tau

    # ------------------------------------------------------------------ energy
    def kinetic_energy(self, x, xdot) -> float:
        """Kinetic energy of the assembled tree [J] (Pinocchio, rotor armature included)."""
        tree = self.assemble(x, xdot)
        return float(pin.computeKineticEnergy(self.model, self.data, tree.q, tree.v))

    def potential_energy(self, x) -> float:
        """Gravitational potential energy [J] (zero reference at the base frame's z = 0)."""
        tree = self.assemble(x)
        return float(pin.computePotentialEnergy(self.model, self.data, tree.q))

    # ------------------------------------------------------------------ stepping
    def step(self, x, xdot, tau, dt: float):
        """One RK4 step of the plate state under a held torque τ; returns (x, ẋ).

        Integration happens in the independent coordinates (x, ẋ); the tree is
        rebuilt from them at every evaluation, so the loops stay closed.
        """
        x, xdot, tau = _state(x, xdot, tau)
        if x.ndim != 1:
            raise InvalidInputError("step takes a single state")
        if not (isinstance(dt, (int, float)) and not isinstance(dt, bool) and math.isfinite(dt) and dt > 0):
            raise InvalidInputError(f"dt must be a positive number of seconds, got {dt!r}")
        xn, vn = self.step_floats(tuple(x.tolist()), tuple(xdot.tolist()), tau.tolist(), float(dt))
        return np.array(xn), np.array(vn)

    def step_floats(self, x, xdot, tau, h: float, steps: int = 1):
        """``steps`` RK4 steps of h [s] under a held τ, on float sequences (the simulation's hot
        path; no validation): exactly ``rk4_floats(self.acceleration, …)`` repeated.

        For r4pin's own (leg-major) URDF without friction, each of the four
        evaluations is one compiled call (:func:`r4pin._kernels.rk4_stage`:
        the stage's state and the tree assembled there) and one
        ``constraintDynamics``; otherwise (and in a subclass that overrides
        :meth:`acceleration`) it is :meth:`acceleration` four times.
        """
        if not self._leg_major or self.friction is not None or type(self).acceleration is not _ACCELERATION:
            for _ in range(steps):
                x, xdot = rk4_floats(self.acceleration, x, xdot, tau, h)
            return x, xdot
        tau_tree = self._tau
        m0, m1, m2, m3 = self._motor_list
        tau_tree[m0], tau_tree[m1], tau_tree[m2], tau_tree[m3] = tau[0], tau[1], tau[2], tau[3]
        model, data, cmodels, cdatas, prox = self.model, self.data, self._cmodels, self._cdatas, self.prox
        hot, work, q, v = self._scalar.hot, self._rk4_work, self._rk4_q, self._rk4_v
        dynamics, begin, stage, end, ok = (pin.constraintDynamics, _kernels.rk4_begin, _kernels.rk4_stage,
                                           _kernels.rk4_end, _kernels.OK)
        x, xdot = tuple(x), tuple(xdot)
        for _ in range(steps):
            status = begin(hot, x, xdot, work)
            if status == ok:
                status = stage(hot, 1, dynamics(model, data, q, v, tau_tree, cmodels, cdatas, prox), h, work)
            if status == ok:
                status = stage(hot, 2, dynamics(model, data, q, v, tau_tree, cmodels, cdatas, prox), h, work)
            if status == ok:
                status = stage(hot, 3, dynamics(model, data, q, v, tau_tree, cmodels, cdatas, prox), h, work)
            if status == ok:
                status, x, xdot = end(dynamics(model, data, q, v, tau_tree, cmodels, cdatas, prox), h, work)
            if status != ok:  # the step again through acceleration(), which raises the typed error
                start = tuple(work[30:33].tolist()), tuple(work[33:36].tolist())
                rk4_floats(self.acceleration, *start, tau, h)
                raise SingularityError(f"the closed-loop step failed at x = {start[0]}",  # pragma: no cover
                                       kind="parallel", measure=0.0)
        return x, xdot


_ACCELERATION = ClosedLoopModel.acceleration  # step_floats fuses it unless a subclass overrides it


def rk4_step(accel, x, v, tau, dt: float):
    """Classical RK4 for ẍ = accel(x, ẋ, τ) with τ held over the step."""
    k1v = accel(x, v, tau)
    k1x = v
    k2v = accel(x + 0.5 * dt * k1x, v + 0.5 * dt * k1v, tau)
    k2x = v + 0.5 * dt * k1v
    k3v = accel(x + 0.5 * dt * k2x, v + 0.5 * dt * k2v, tau)
    k3x = v + 0.5 * dt * k2v
    k4v = accel(x + dt * k3x, v + dt * k3v, tau)
    k4x = v + dt * k3v
    return (x + dt / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x), v + dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v))


def _batch_forward_dynamics(model, x, xdot, tau, full_output: bool) -> np.ndarray:
    """``model.forward_dynamics`` state by state over a batch (..., 3), (..., 3), (..., 4): (..., 3)."""
    if full_output:
        raise InvalidInputError("full_output takes a single state, not a batch")
    flat = [model.forward_dynamics(a, b, c) for a, b, c in
            zip(x.reshape(-1, 3), xdot.reshape(-1, 3), tau.reshape(-1, 4), strict=True)]
    return np.array(flat).reshape(x.shape)


def _state(x, xdot, tau):
    x = as_points(x, 3, "x")
    xdot = as_points(xdot, 3, "xdot")
    same_batch(x, xdot, "x and xdot")
    if tau is not None:
        tau = as_points(tau, N_LEGS, "tau")
        same_batch(x, tau, "x and tau")
    return x, xdot, tau


def _build_model(text: str, source: str) -> pin.Model:
    try:
        model = pin.buildModelFromXML(text)
    except Exception as exc:  # Pinocchio raises plain ValueError/RuntimeError
        raise ModelFileError(f"{source}: Pinocchio cannot build a model from it: {exc}") from exc
    for name in tree_configuration_names():
        if not model.existJointName(name):
            raise ModelFileError(f"{source}: no joint named {name!r}; an R4 tree needs {tree_configuration_names()}")
        jid = model.getJointId(name)
        if model.nqs[jid] != 1 or model.nvs[jid] != 1:
            raise ModelFileError(f"{source}: joint {name!r} must have one degree of freedom")
    if model.nv != 15:
        raise ModelFileError(f"{source}: expected 15 joints' worth of DoF, got nv = {model.nv}")
    return model


def read_urdf(path: str | Path) -> tuple[str, str]:
    """(text, source name) of a URDF file; ModelFileError if it cannot be read."""
    path = Path(path)
    try:
        return path.read_text(), str(path)
    except OSError as exc:
        raise ModelFileError(f"{path}: cannot read the URDF: {exc}") from exc


def closure_jacobian(model: pin.Model, data: pin.Data, frames, q_tree) -> np.ndarray:
    """Stacked J (3·k × nv) of k point closures (frame id pairs): d/dt (p_a − p_b) = J·v, base-frame components."""
    pin.computeJointJacobians(model, data, q_tree)
    pin.updateFramePlacements(model, data)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    return np.vstack([pin.getFrameJacobian(model, data, a, lwa)[:3] - pin.getFrameJacobian(model, data, b, lwa)[:3]
                      for a, b in frames])


def closure_drift(model: pin.Model, data: pin.Data, frames, q_tree, v_tree) -> np.ndarray:
    """γ (3·k,): the closures' relative classical acceleration at zero joint acceleration (J·a + γ = 0)."""
    pin.forwardKinematics(model, data, q_tree, v_tree, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    return np.concatenate([pin.getFrameClassicalAcceleration(model, data, a, lwa).linear
                           - pin.getFrameClassicalAcceleration(model, data, b, lwa).linear for a, b in frames])


def point_closures(model: pin.Model, closures: list[Closure], source: str, expected: int = N_LEGS,
                   what: str = "the R4"):
    """Pinocchio 3-D point constraints (LOCAL) for frame-pair closures, and the frame id pairs.

    Raises ModelFileError if a frame is missing or the count is not ``expected``.
    """
    if len(closures) != expected:
        raise ModelFileError(f"{source}: {what} has {expected} loop closures, the file declares {len(closures)}")
    cmodels = pin.StdVec_RigidConstraintModel()
    frames = []
    for c in closures:
        ids = []
        for name in (c.frame1, c.frame2):
            if not model.existFrame(name):
                raise ModelFileError(f"{source}: closure {c.name!r} names frame {name!r}, which the URDF lacks")
            ids.append(model.getFrameId(name))
        f1, f2 = (model.frames[i] for i in ids)
        cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, f1.parentJoint, f1.placement,
                                      f2.parentJoint, f2.placement, pin.ReferenceFrame.LOCAL)
        cm.name = c.name
        cmodels.append(cm)
        frames.append(tuple(ids))
    return cmodels, frames
