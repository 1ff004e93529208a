"""The R4 in MuJoCo (the optional ``mujoco`` dependency): :class:`MujocoR4` loads the MJCF of
:mod:`.mjcf_writer` and maps the closed-loop model's states onto MuJoCo's ``qpos``/``qvel`` **by joint name**
(:func:`joint_index_map`, :func:`tree_state_to_mujoco`), with MuJoCo's dense mass matrix
(:func:`full_mass_matrix`) and the import of MuJoCo refused with the install command when it is missing or
too old (:func:`require_mujoco`). MuJoCo before 3.7 leaves J̇·q̇ out of its equality constraints' reference
acceleration: at 2 m/s the plate accelerations are then 6 % off in the median, 40 % at worst (measured with
3.3.7, 3.5.0 and 3.6.0 by ``validation/models/mujoco_crosscheck.py``), so those versions are refused.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidInputError, ModelFileError, R4Error
from ..models.description import tree_configuration_names
from ..robot.params import N_LEGS, R4Params
from .mjcf_writer import mjcf_string

__all__ = ["INSTALL_HINT", "MIN_MUJOCO_VERSION", "MujocoUnavailableError", "require_mujoco", "joint_index_map",
           "tree_state_to_mujoco", "full_mass_matrix", "MujocoR4"]

#: How to get the optional MuJoCo dependency.
INSTALL_HINT = 'pip install "r4pin[mujoco]"'

#: Oldest MuJoCo whose equality constraints include J̇·q̇ in their reference
#: acceleration (measured: 3.6.0 does not, 3.7.0 does).
MIN_MUJOCO_VERSION = (3, 7, 0)


class MujocoUnavailableError(R4Error, ImportError):
    """MuJoCo is missing, or too old to simulate the R4's closures correctly."""


def require_mujoco():
    """Import and return the ``mujoco`` module, or fail with the install command.

    Raises:
        MujocoUnavailableError: MuJoCo is not installed, or is older than
            :data:`MIN_MUJOCO_VERSION` (before 3.7 the equality constraints'
            reference acceleration leaves out J̇·q̇: at 2 m/s the plate
            accelerations are then 6 % off in the median, 40 % at worst).
    """
    try:
        import mujoco
    except ImportError as exc:
        raise MujocoUnavailableError(f"this needs MuJoCo, which is not installed: {INSTALL_HINT}") from exc
    version = _version_tuple(getattr(mujoco, "__version__", "0"))
    if version < MIN_MUJOCO_VERSION:
        wanted = ".".join(map(str, MIN_MUJOCO_VERSION))
        raise MujocoUnavailableError(
            f"MuJoCo {mujoco.__version__} is too old: the R4's loop closures need MuJoCo >= {wanted} "
            f"(older versions drop the J̇·q̇ term of equality constraints); upgrade with {INSTALL_HINT}")
    return mujoco


def _version_tuple(text: str) -> tuple[int, ...]:
    parts = []
    for piece in text.split(".")[:3]:
        digits = "".join(ch for ch in piece if ch.isdigit()) or "0"
        parts.append(int(digits))
    return tuple(parts)


def full_mass_matrix(model, data) -> np.ndarray:
    """MuJoCo's dense joint-space mass matrix (nv, nv), armature included, after mj_forward
    (or mj_kinematics + mj_comPos + mj_crb). MuJoCo 4 keeps it in ``d.M`` and takes
    ``mj_fullM(m, d, dst)``; older versions take ``mj_fullM(m, dst, d.qM)``."""
    mujoco = require_mujoco()
    out = np.zeros((model.nv, model.nv))
    try:
        mujoco.mj_fullM(model, data, out)
    except TypeError:
        mujoco.mj_fullM(model, out, data.qM)
    return out


def joint_index_map(pin_model, mj_model) -> dict[str, tuple[int, int, int, int]]:
    """For every 1-DoF joint of a Pinocchio model, by name: (pin idx_q, pin idx_v, mj qposadr, mj dofadr).

    Raises:
        ModelFileError: a joint is missing from the MuJoCo model, or either side
            has joints the other lacks.
    """
    mujoco = require_mujoco()
    out = {}
    for jid in range(1, pin_model.njoints):
        name = pin_model.names[jid]
        if pin_model.nqs[jid] != 1 or pin_model.nvs[jid] != 1:
            raise ModelFileError(f"joint {name!r} of the Pinocchio model is not a 1-DoF joint")
        mj = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if mj < 0:
            raise ModelFileError(f"the MuJoCo model has no joint named {name!r}")
        out[name] = (int(pin_model.idx_qs[jid]), int(pin_model.idx_vs[jid]),
                     int(mj_model.jnt_qposadr[mj]), int(mj_model.jnt_dofadr[mj]))
    if mj_model.njnt != len(out) or mj_model.nv != pin_model.nv:
        raise ModelFileError(f"the models differ: {mj_model.njnt} MuJoCo joints, {len(out)} Pinocchio joints")
    return out


def tree_state_to_mujoco(q_tree, v_tree, pin_model, mj_model) -> tuple[np.ndarray, np.ndarray]:
    """Map a Pinocchio-order tree state (e.g. ``ClosedLoopModel.assemble(x, ẋ)``) to MuJoCo's
    (qpos, qvel), joint by joint **by name** (not by position)."""
    q_tree = np.asarray(q_tree, dtype=float)
    v_tree = np.asarray(v_tree, dtype=float)
    qpos, qvel = np.zeros(mj_model.nq), np.zeros(mj_model.nv)
    for iq, iv, jq, jv in joint_index_map(pin_model, mj_model).values():
        qpos[jq] = q_tree[iq]
        qvel[jv] = v_tree[iv]
    return qpos, qvel


class MujocoR4:
    """The R4 in MuJoCo, built from :func:`mjcf_string`, with the state handling of
    :class:`r4pin.ClosedLoopModel`: plate state (x, ẋ) in, plate acceleration out.

    Args:
        params, timestep, gravity, and ``options``: as :func:`mjcf_string`.

    Attributes:
        model, data: ``mujoco.MjModel`` and ``mujoco.MjData``.
        qpos_index, dof_index: (15,) MuJoCo addresses of the tree joints in
            r4pin's order (``description.tree_configuration_names``), found by name.
        plate_dofs: (3,) dof addresses of ``plate_x``, ``plate_y``, ``plate_z``.
    """

    def __init__(self, params: R4Params | None = None, timestep: float = 1e-4, gravity: bool = True, **options):
        mujoco = require_mujoco()
        self._mj = mujoco
        self.params = params if params is not None else R4Params()
        self.gravity = bool(gravity)
        self.options = dict(options, timestep=timestep)
        self.xml = mjcf_string(self.params, timestep, gravity, **options)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        jid = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in tree_configuration_names()]
        self.qpos_index = np.array([self.model.jnt_qposadr[j] for j in jid])
        self.dof_index = np.array([self.model.jnt_dofadr[j] for j in jid])
        self.plate_dofs = self.dof_index[-3:]
        self._plate_qpos = self.qpos_index[-3:]
        self._sites = [(mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, f"leg{i}_forearm_tip"),
                        mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, f"leg{i}_plate_anchor"))
                       for i in range(N_LEGS)]
        self.actuators = np.array([mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"leg{i}_motor")
                                   for i in range(N_LEGS)])

    def __repr__(self) -> str:
        return f"MujocoR4(gravity={self.gravity}, options={self.options})"

    # ------------------------------------------------------------------ state
    def set_plate_state(self, x, xdot=None) -> None:
        """Put MuJoCo in the exact assembled state for plate state (x, ẋ) (closed loops, consistent rates)."""
        from .._validate import as_points
        from ..models.tree import assemble_tree

        x = as_points(x, 3, "x")
        xdot = np.zeros(3) if xdot is None else as_points(xdot, 3, "xdot")
        q_r, v_r = assemble_tree(self.params, x, xdot)
        self.data.qpos[self.qpos_index] = q_r
        self.data.qvel[self.dof_index] = v_r
        self._mj.mj_forward(self.model, self.data)

    def set_tree_state(self, q_tree, v_tree, pin_model) -> None:
        """Set MuJoCo's state from a Pinocchio-order tree state, mapping joints by name."""
        qpos, qvel = tree_state_to_mujoco(q_tree, v_tree, pin_model, self.model)
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        self._mj.mj_forward(self.model, self.data)

    def reset_to_home(self) -> None:
        """Load keyframe ``home`` (state and holding torques) and run mj_forward."""
        key = self._mj.mj_name2id(self.model, self._mj.mjtObj.mjOBJ_KEY, "home")
        self._mj.mj_resetDataKeyframe(self.model, self.data, key)
        self._mj.mj_forward(self.model, self.data)

    @property
    def plate_position(self) -> np.ndarray:
        """x [m] (3,), the slides' qpos."""
        return self.data.qpos[self._plate_qpos].copy()

    @property
    def plate_velocity(self) -> np.ndarray:
        """ẋ [m/s] (3,)."""
        return self.data.qvel[self.plate_dofs].copy()

    def closure_residual(self) -> np.ndarray:
        """Tip − anchor of each loop in the world frame [m], (4, 3), at the last kinematics pass."""
        return np.array([self.data.site_xpos[a] - self.data.site_xpos[b] for a, b in self._sites])

    def closure_jacobian(self) -> tuple[np.ndarray, np.ndarray]:
        """(J, J̇·q̇) of the four closures at the current state (after mj_forward), from MuJoCo's
        own site Jacobians: J (12, nv) in MuJoCo's dof order with d/dt (tip_i − anchor_i) = J·q̇,
        and the drift J̇·q̇ (12,) [m/s²]. For diagnostics: a rigid solve or a projection."""
        m, d, mj = self.model, self.data, self._mj
        jac, drift = np.zeros((3 * N_LEGS, m.nv)), np.zeros(3 * N_LEGS)
        jp, jd = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        for i, pair in enumerate(self._sites):
            for sign, site in zip((1.0, -1.0), pair, strict=True):
                mj.mj_jacSite(m, d, jp, None, site)
                mj.mj_jacDot(m, d, jd, None, d.site_xpos[site], m.site_bodyid[site])
                jac[3 * i:3 * i + 3] += sign * jp
                drift[3 * i:3 * i + 3] += sign * (jd @ d.qvel)
        return jac, drift

    # ------------------------------------------------------------------ dynamics
    def _set_torque(self, tau) -> None:
        from .._validate import as_points

        tau = as_points(tau, N_LEGS, "tau")
        if tau.ndim != 1:
            raise InvalidInputError(f"tau must have shape (4,), got {tau.shape}")
        self.data.ctrl[self.actuators] = tau

    def forward_dynamics(self, x, xdot, tau) -> np.ndarray:
        """Plate acceleration ẍ [m/s²] (3,) from mj_forward at the assembled state (x, ẋ), d.ctrl = τ.

        τ beyond ±Γmax is saturated by MuJoCo (ctrllimited).
        """
        from .._validate import as_points

        x = as_points(x, 3, "x")
        if x.ndim != 1:
            raise InvalidInputError("forward_dynamics takes a single state")
        self._set_torque(tau)
        self.set_plate_state(x, xdot)  # runs mj_forward
        return self.data.qacc[self.plate_dofs].copy()

    def step(self, tau, n: int = 1) -> None:
        """``n`` calls of mj_step with d.ctrl = τ held."""
        self._set_torque(tau)
        for _ in range(int(n)):
            self._mj.mj_step(self.model, self.data)

    def projected_acceleration(self) -> np.ndarray:
        """d.qacc projected onto the closures' feasible motions in the kinetic-energy metric [m/s²], (3,):
        ẍ = (SᵀMS)⁻¹·SᵀM·(q̈ − Ṡẋ), S (nv×3) the basis of ker J with plate rows I₃. The soft
        constraints' error is a closure-force error, orthogonal to these motions; this removes it.
        Call after :meth:`forward_dynamics` (or mj_forward)."""
        m, d = self.model, self.data
        jac, drift = self.closure_jacobian()
        plate = self.plate_dofs
        dep = np.setdiff1d(np.arange(m.nv), plate)
        s = np.zeros((m.nv, 3))
        s[plate] = np.eye(3)
        s[dep] = -np.linalg.solve(jac[:, dep], jac[:, plate])
        a0 = np.zeros(m.nv)  # Ṡ·ẋ: the feasible tree acceleration at ẍ = 0
        a0[dep] = -np.linalg.solve(jac[:, dep], drift)
        mass = full_mass_matrix(m, d)
        return np.linalg.solve(s.T @ mass @ s, s.T @ mass @ (d.qacc - a0))

    def mass_matrix(self) -> np.ndarray:
        """The tree mass matrix (15, 15) [kg, kg·m, kg·m²] at the current state, armature included,
        in r4pin's joint order (``tree_configuration_names``)."""
        m = full_mass_matrix(self.model, self.data)
        return m[np.ix_(self.dof_index, self.dof_index)]

    @property
    def total_mass(self) -> float:
        """Sum of all body masses [kg]."""
        return float(self._mj.mj_getTotalmass(self.model))
