"""The full rigid-body model of the R4: a URDF tree whose four loops Pinocchio
closes with its constraint dynamics (docs/model.md §2, "full rigid-body model").

Assumptions (not in the paper): the arm is a uniform rod (inertia Iarm about
the actuator axis, mass 3·Iarm/li² at li/2 for gravity); the rotor inertia
Iact is the motor joint's armature; each parallelogram is one thin rod of
mass Mforearm from B_i to C_i with no inertia about its axis (uniform, a
dumbbell, or a mix: ``forearm``), hung on a spin-free universal joint; the
plate (mass Mtp) only translates; gravity (0, 0, −9.81) m/s² on by default;
friction at the motor joints optional (off by default).

Coordinates. The tree has 15 joints: four motors q, four universal joints
(two angles each) and the plate's three prismatic joints, whose values are
the plate position x. The mechanism has 3 DoF; x is its independent
coordinate. Every function takes the plate state (x, ẋ), builds the unique
consistent ("assembled") tree state from it in closed form
(:mod:`r4pin.models.tree`), and works there; the simulation integrates (x, ẋ), so
the loops stay closed to round-off at every step, however long the run.

Dynamics. With tree mass matrix M_t (armature included), the stacked
constraint Jacobian J (12×15, J·v = 0) and its drift γ (J·a + γ = 0),
Pinocchio's ``constraintDynamics`` solves the KKT system

    M_t·a + h(q, v) = τ_t + Jᵀ·λ,     J·a = −γ

for the tree accelerations a; ẍ is a's plate part. The reduced task-space
equation, with v = S(x)·ẋ (S: 15×3 basis of ker J whose plate rows are I₃,
motor rows Jm) and a₀ = Ṡ·ẋ, is

    M(x)·ẍ + c(x, ẋ) + g(x) = Jmᵀ·τ,  M = Sᵀ·M_t·S, c + g = Sᵀ·rnea(q, v, a₀),

the counterpart of the simplified model's Mtot·I + Jmᵀ·Itot·Jm.

The motor friction is :mod:`.friction`'s, the fast paths (the compiled stepper and terms of r4pin.models.plant)
are :mod:`.closed_loop_fast`'s; this module exports their names.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .._validate import as_points, finite_result, flag, path, real
from ..errors import InvalidInputError, InvalidParameterError, ModelFileError
from ..robot.kinematics import null_space, pseudo_inverse
from ..robot.params import N_LEGS, R4Params, robot
from . import closed_loop_fast, tree
from .closed_loop_fast import _check_finite, rk4_finish, rk4_stage  # noqa: F401
from .description import default_closures, load_closures, tree_configuration_names, urdf_string
from .friction import Friction
from .loop_model import (
    LoopClosedTree,
    batch_forward_dynamics,
    closure_drift,
    closure_jacobian,
    plate_state,
    point_closures,
    read_urdf,
)
from .plant import TREE, SlowPathWarning, no_friction, plant_kernel
from .simplified import TaskSpaceTerms
from .tree import TreeAssembly, TreeState, assemble_tree
from .tree_terms import model_parameters, r4_topology_mismatch

__all__ = [
    "ClosedLoopModel",
    "Friction",
    "TreeState",
    "ConstraintDynamicsSolution",
    "KKT_SETTINGS",
    "assemble_tree",
    "point_closures",
    "closure_jacobian",
    "closure_drift",
    "read_urdf",
]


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


class ClosedLoopModel(LoopClosedTree):
    """Full closed-loop rigid-body dynamics of the R4 on Pinocchio.

    Same task-space interface as :class:`r4pin.SimplifiedModel`
    (``forward_dynamics``, ``inverse_dynamics``, ``task_space_terms``,
    ``mass_matrix``); see the module docstring for the equations.

    Args:
        params: the robot (its per-leg geometric errors, if any, are built
            into the tree).
        gravity: include gravity (0, 0, −params.gravity).
        friction: optional :class:`Friction` at the motor joints.
        forearm: how each forearm's mass Mforearm is spread along it:
            ``"rod"`` (uniform thin rods, the default), ``"dumbbell"``
            (Mforearm/2 at each end: the paper's mass split made exact), or a
            number w in [0, 1], the share of the mass at the two ends
            (0 = rod, 1 = dumbbell).
        urdf: optional path of a URDF to load instead of generating one (it
            must follow r4pin's joint and frame naming, ``r4pin urdf``).
        closures: optional path of a closures TOML (default: the four
            ``leg{i}_forearm_tip`` ↔ ``leg{i}_plate_anchor`` pairs).
        generated: how the fast paths (simulation, computed torque) evaluate
            the dynamics: None (default) with the generated code of
            r4pin.models.tree_terms when the parsed model has the R4 topology it was
            generated for, else with ``constraintDynamics`` (said once, as a
            :class:`r4pin.SlowPathWarning`); True requires the generated code
            (ModelFileError if the topology differs); False always uses
            ``constraintDynamics``. ``forward_dynamics`` is always
            ``constraintDynamics`` (the reference).
    """

    PHYSICS = ("forward_dynamics", "task_space_terms", "inverse_dynamics", "mass_matrix")

    def __init__(
        self,
        params: R4Params | None = None,
        gravity: bool = True,
        friction: Friction | None = None,
        forearm: str | float = "rod",
        urdf: str | Path | None = None,
        closures: str | Path | None = None,
        generated: bool | None = None,
    ):
        params = R4Params() if params is None else robot(params, error=InvalidParameterError)
        gravity = flag(gravity, "gravity", error=InvalidParameterError)
        if generated is not None:
            generated = flag(generated, "generated", error=InvalidParameterError)
        if friction is not None and not isinstance(friction, Friction):
            raise InvalidParameterError(f"friction must be a Friction or None, got {friction!r}", "friction")
        if not isinstance(forearm, str):
            forearm = real(forearm, "forearm", low=0.0, high=1.0, error=InvalidParameterError)
        urdf = None if urdf is None else path(urdf, "urdf", error=InvalidParameterError)
        closures = None if closures is None else path(closures, "closures", error=InvalidParameterError)
        self.friction = friction
        self.forearm = forearm
        text, source = read_urdf(urdf) if urdf is not None else (urdf_string(params, forearm), "generated URDF")
        found = load_closures(closures) if closures is not None else default_closures()
        self._build(params, gravity, text, source, found, N_LEGS, "the R4", _check_tree)
        names = tree_configuration_names()
        #: Pinocchio's index of each r4pin-order tree coordinate (motors, (swing, tilt) per leg, plate x, y, z)
        self._idx = np.array([self.model.idx_vs[self.model.getJointId(n)] for n in names])
        self._plate = self._idx[-3:]
        self._assembly = TreeAssembly(self.params, self._idx, self._idx)
        #: Proximal settings for constraintDynamics (KKT_SETTINGS)
        self.prox = pin.ProximalSettings(*KKT_SETTINGS)
        nv = self.model.nv
        self._q, self._v, self._tau, self._zero = np.zeros(nv), np.zeros(nv), np.zeros(nv), np.zeros(nv)
        # for the float terms: the KKT factorisation constraintDynamics leaves in data (a reference,
        # updated by every call), and unit loads on the plate's three joints (constraint rows first)
        self._chol = self.data.constraint_chol
        n_c = sum(cm.residualSize() for cm in self._cmodels)
        self._plate_rhs = np.zeros((n_c + nv, 3))
        for j, k in enumerate(self._plate.tolist()):
            self._plate_rhs[n_c + k, j] = 1.0
        self._plate_rows = [n_c + k for k in self._plate.tolist()]
        self._parameters = self._generated_parameters(generated, source)

    def _generated_parameters(self, generated: bool | None, source: str):
        """The generated terms' parameter vector for this model, or None where they do not apply."""
        if generated is False:
            return None
        mismatch = r4_topology_mismatch(self.model)
        if mismatch is None:
            return model_parameters(self.model)
        if generated:
            raise ModelFileError(f"{source}: the generated closed-loop terms do not apply: {mismatch}")
        key = (source, mismatch)
        if key not in _TOPOLOGY_NOTED:
            _TOPOLOGY_NOTED.add(key)
            warnings.warn(f"{source}: {mismatch}; the closed-loop fast paths use constraintDynamics instead of the "
                          "generated terms (same physics, slower)", SlowPathWarning, stacklevel=3)
        return None

    @property
    def uses_generated_terms(self) -> bool:
        """True if the fast paths evaluate the dynamics with the generated code (r4pin.models.tree_terms)."""
        return self._parameters is not None and not self.physics_overrides()

    def _friction_array(self) -> np.ndarray:
        if self.friction is None:
            return no_friction()
        f = self.friction
        return np.concatenate([np.broadcast_to(np.asarray(f.viscous, dtype=float), (N_LEGS,)),
                               np.broadcast_to(np.asarray(f.coulomb, dtype=float), (N_LEGS,)),
                               [float(f.coulomb_velocity)]])

    def kernel(self):
        """The model as a compiled run takes it (r4pin.models.plant.PlantKernel, on the generated terms), or None
        (constraintDynamics path, or a subclass that overrides the physics)."""
        if self._parameters is None or not self._fast_path_allowed():
            return None
        from .tree_terms import PARAMETERS_PER_JOINT

        plate = (self.model.getJointId("plate_z") - 1) * PARAMETERS_PER_JOINT + 12  # its inertia's mass
        return plant_kernel(TREE, self._assembly.table, 0.0, 0.0, self._parameters, self._idx.reshape(-1, 1),
                            self._friction_array(), plate)

    def __repr__(self) -> str:
        fr = "none" if self.friction is None else repr(self.friction)
        return f"ClosedLoopModel(gravity={self.gravity}, friction={fr}, forearm={self.forearm!r})"

    # ------------------------------------------------------------------ assembly
    def assemble(self, x, xdot=None) -> TreeState:
        """The exact consistent tree state (Pinocchio order) for plate state (x, ẋ)."""
        x, xdot = _one_state(x, xdot)
        q, v = np.empty(self.model.nq), np.empty(self.model.nv)
        self._assembly.into(x, xdot, q, v)
        return TreeState(q, v)

    def velocity_basis(self, x, xdot=None) -> tuple[np.ndarray, np.ndarray]:
        """(S, a₀) at the plate state (x, ẋ), closed form (r4pin.models.tree): S (nv, 3) with v = S·ẋ
        (plate rows I₃, motor rows Jm), a₀ = Ṡ·ẋ (nv,), the tree acceleration at ẍ = 0 [rad/s², m/s²]."""
        x, xdot = _one_state(x, xdot)
        nv = self.model.nv
        s, a0 = np.empty((nv, 3)), np.empty(nv)
        self._assembly.basis_into(x, xdot, np.empty(nv), np.empty(nv), s, a0)
        return s, a0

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
            s, _ = self.velocity_basis(x)
            step = np.linalg.lstsq(s, q_tree - self.assemble(x).q, rcond=None)[0]
            x = x + step
            if np.max(np.abs(step)) < tol:
                break
        if v_tree is None:
            return x, np.zeros(3)
        v_tree = as_points(v_tree, self.model.nv, "v_tree")
        s, _ = self.velocity_basis(x)
        m = self._tree_mass(self.assemble(x).q)
        return x, np.linalg.solve(s.T @ m @ s, s.T @ m @ v_tree)

    def _tree_mass(self, q_tree) -> np.ndarray:
        m = pin.crba(self.model, self.data, q_tree)
        return np.triu(m) + np.triu(m, 1).T

    # ------------------------------------------------------------------ dynamics
    def _tree_torque(self, tau, v_tree: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        tau_tree = np.zeros(self.model.nv) if out is None else out
        motor = np.asarray(tau, dtype=float)
        if self.friction is not None:
            motor = motor - self.friction.torque(v_tree[self._motor])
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
        x, xdot, tau = plate_state(x, xdot, tau)
        if x.ndim > 1:
            return batch_forward_dynamics(self, x, xdot, tau, full_output)
        q, v = self._q, self._v
        self._assembly.into(x, xdot, q, v)
        a = pin.constraintDynamics(self.model, self.data, q, v, self._tree_torque(tau, v, self._tau), self._cmodels,
                                   self._cdatas, self.prox)
        xddot = np.array(a[self._plate])
        if not np.isfinite(xddot).all():
            self._refuse_nonfinite(xddot, x, xdot, tau)
        if not full_output:
            return xddot
        a = np.array(a)
        forces = np.array([np.array(cd.contact_force.linear) for cd in self._cdatas])
        residual = np.linalg.norm(self.constraint_jacobian(q) @ a + self.constraint_drift(q, v))
        return ConstraintDynamicsSolution(xddot, TreeState(q.copy(), v.copy()), a, forces, float(residual))

    def task_space_terms(self, x, xdot) -> TaskSpaceTerms:
        """M(x) (3×3), c(x, ẋ), g(x) and Jm of M·ẍ + c + g = Jmᵀ·τ (friction excluded):
        M = SᵀM_tS, c + g = Sᵀ·rnea(q, v, a₀), g = Sᵀ·g_t (Pinocchio's crba, rnea and
        generalised gravity at the assembled tree; S, a₀ from :meth:`velocity_basis`)."""
        x, xdot, _ = plate_state(x, xdot)
        if x.ndim > 1:
            parts = [self.task_space_terms(a, b) for a, b in zip(x.reshape(-1, 3), xdot.reshape(-1, 3), strict=True)]
            lead = x.shape[:-1]
            shapes = {"mass": (3, 3), "bias": (3,), "gravity": (3,), "jm": (N_LEGS, 3)}  # an empty batch has none
            return TaskSpaceTerms(*(np.array([getattr(p, f) for p in parts], dtype=float).reshape(lead + shape)
                                    for f, shape in shapes.items()))
        nv = self.model.nv
        q, v, s, a0 = np.empty(nv), np.empty(nv), np.empty((nv, 3)), np.empty(nv)
        self._assembly.basis_into(x, xdot, q, v, s, a0)
        m_t = self._tree_mass(q)
        h = pin.rnea(self.model, self.data, q, v, a0)  # M_t·a₀ + C·v + g_t
        gravity = s.T @ pin.computeGeneralizedGravity(self.model, self.data, q)
        bias = s.T @ h - gravity
        finite_result(bias, "the velocity term c", xdot=xdot)
        return TaskSpaceTerms(s.T @ m_t @ s, bias, gravity, s[self._motor].copy())

    def mass_matrix(self, x) -> np.ndarray:
        """Cartesian mass matrix M(x) = SᵀM_tS [kg], (3, 3) (or (..., 3, 3))."""
        x = as_points(x, 3, "x")
        return self.task_space_terms(x, np.zeros_like(x)).mass

    def inverse_dynamics(self, x, xdot, xddot, preload: float = 0.0) -> np.ndarray:
        """Motor torques τ [N·m] (4,) that produce ẍ: the minimum-norm solution
        τ = Hᵀ·(M·ẍ + c + g), plus ``preload`` [N·m] along the unit null vector
        of Jmᵀ (an internal, antagonistic load that moves nothing; leg 0's
        component positive), plus the friction torque if friction is on."""
        x, xdot, _ = plate_state(x, xdot)
        xddot = as_points(xddot, 3, "xddot")
        if xddot.shape != x.shape:
            raise InvalidInputError(f"x and xddot must share their shape, got {x.shape} and {xddot.shape}")
        preload = real(preload, "preload", unit="N·m")
        if x.ndim > 1:
            flat = [self.inverse_dynamics(a, b, c, preload) for a, b, c in
                    zip(x.reshape(-1, 3), xdot.reshape(-1, 3), xddot.reshape(-1, 3), strict=True)]
            return np.array(flat).reshape(x.shape[:-1] + (N_LEGS,))
        terms = self.task_space_terms(x, xdot)
        tau = pseudo_inverse(terms.jm).T @ (terms.mass @ xddot + terms.bias + terms.gravity)
        if preload:
            tau = tau + preload * null_space(terms.jm)
        if self.friction is not None:
            tau = tau + self.friction.torque(terms.jm @ xdot)
        finite_result(tau, "the torques τ", xdot=xdot, xddot=xddot, preload=preload)
        return tau

    def _refuse_nonfinite(self, xddot, x, xdot, tau):
        """A non-finite ẍ: an overflow if the same state at rest and without torque gives a finite one
        (InvalidInputError naming the inputs), else a singular KKT system (SingularityError)."""
        q, v = self._q, self._v
        self._assembly.into(x, np.zeros(3), q, v)
        zero = np.zeros(N_LEGS)
        a = pin.constraintDynamics(self.model, self.data, q, v, self._tree_torque(zero, v, self._tau), self._cmodels,
                                   self._cdatas, self.prox)
        if np.isfinite(np.asarray(a)[self._plate]).all():
            finite_result(xddot, "the plate acceleration ẍ", xdot=xdot, tau=tau)
        _check_finite(xddot, x)

    # ------------------------------------------------------------------ stepping (step: LoopClosedTree)
    def fast_stepper(self, h: float, substeps: int):
        """``substeps`` RK4 steps of h [s] (r4pin.models.plant): one compiled call on the generated terms
        (r4pin.models.tree_dynamics), or, where they do not apply, each stage one compiled call (the stage's
        state, the tree assembled there) and one ``constraintDynamics``; None in a subclass that
        overrides the physics."""
        return closed_loop_fast.fast_stepper(self, h, substeps)

    def fast_terms(self):
        """(x, v) ↦ (M as 6 numbers, c + g (3)) from one constraint-dynamics solve (r4pin.models.plant), or None
        in a subclass that overrides the physics.

        On the generated terms, M and h directly (r4pin.models.tree_dynamics.terms). Otherwise
        one solve at zero torque gives the free plate acceleration
        ẍ₀ = −M⁻¹·(c + g); the KKT factorisation it leaves in ``data`` gives
        M⁻¹ (the plate response to unit forces on its joints), so
        M = (M⁻¹)⁻¹ and c + g = −M·ẍ₀: the quantities of :meth:`task_space_terms`
        by another algorithm (friction excluded, as there).
        """
        return closed_loop_fast.fast_terms(self)


_TOPOLOGY_NOTED: set = set()

#: constraintDynamics settings (accuracy, μ, iterations) for the R4's four loops: they are not redundant,
#: so μ = 0 and one iteration solve the KKT system exactly
KKT_SETTINGS = (1e-12, 0.0, 1)


def _one_state(x, xdot):
    x = as_points(x, 3, "x")
    v = np.zeros(3) if xdot is None else as_points(xdot, 3, "xdot")
    if x.shape != (3,) or v.shape != (3,):
        raise InvalidInputError(f"one plate state of shape (3,) is needed, got x {x.shape} and xdot {v.shape}")
    return x, v


def _check_tree(model: pin.Model, source: str) -> None:
    for name in tree_configuration_names():
        if not model.existJointName(name):
            raise ModelFileError(f"{source}: no joint named {name!r}; an R4 tree needs {tree_configuration_names()}")
        jid = model.getJointId(name)
        if model.nqs[jid] != 1 or model.nvs[jid] != 1:
            raise ModelFileError(f"{source}: joint {name!r} must have one degree of freedom")
    if model.nv != tree.TREE_SIZE:
        raise ModelFileError(f"{source}: expected 15 joints' worth of DoF, got nv = {model.nv}")
