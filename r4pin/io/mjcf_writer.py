"""The MJCF (MuJoCo) description of the R4, the same mechanism as ClosedLoopModel: :func:`mjcf_string` writes
plain XML from :class:`r4pin.R4Params` (it needs no MuJoCo), :func:`write_mjcf` writes it to a file;
:mod:`.mujoco_r4` loads it into MuJoCo.

The model (docs/model.md §1–2; the same tree and joint names as the URDF of
:mod:`r4pin.models.description`):

- ``base`` (the world body) with visual geoms only;
- per leg i: body ``leg{i}_arm`` at A_i, frame Rz(α_i), on the hinge
  ``leg{i}_motor`` about its y axis (= t_i), ``armature`` = Iact; uniform-rod
  inertia: mass 3·Iarm/li² at li/2, m·li²/12 about the centre perpendicular;
- body ``leg{i}_forearm`` at the elbow (li along the arm) on a universal
  joint written as two hinges in one body, ``leg{i}_elbow_swing`` (y) then
  ``leg{i}_elbow_tilt`` (x, turned by the swing: MuJoCo composes a body's
  joints in order, exactly as the URDF chain through a massless link);
  one thin rod of mass Mforearm from B_i to C_i (the parallelogram's two rods
  are dynamically one, docs/model.md §2), Mforearm·Li²/12 perpendicular (Li²/4 for the
  ``dumbbell`` variant); site ``leg{i}_forearm_tip`` at Li down the rod;
- body ``plate`` on three slides ``plate_x``, ``plate_y``, ``plate_z`` (so
  ``qpos`` of the slides is the plate position x), mass Mtp, a disc of
  radius rtp; sites ``leg{i}_plate_anchor`` at rtp·u_i;
- four ``<equality><connect>`` closures ``leg{i}``: site
  ``leg{i}_forearm_tip`` on site ``leg{i}_plate_anchor``;
- four ``<motor>`` actuators ``leg{i}_motor`` (gear 1, ctrlrange ±Γmax,
  ctrllimited): ``d.ctrl`` is the motor torque τ [N·m], saturated by MuJoCo;
- gravity (0, 0, −params.gravity) or off; contacts disabled (no collision
  geoms at all: every geom has contype = conaffinity = 0); joint limits none;
- keyframe ``home``: the assembled state at params.home, at rest, with the
  minimum-norm torques that hold it against gravity (zero without gravity).

Choices that a rigid-body model does not have to make (numbers measured by
``validation/models/mujoco_crosscheck.py``, MuJoCo 4.0.1):

- **Thin-rod axial inertia.** The model's rods (docs/model.md §2.2) have no inertia about their
  own axis; MuJoCo refuses that ("mass and inertia of moving bodies must be
  larger than mjMINVAL"). Each rod gets ``AXIAL_INERTIA_RATIO`` (1e-6) of its
  perpendicular inertia about its axis (arm 1.25e-9, forearm 1.52e-9 kg·m²).
  The arm never turns about its own axis, so there it changes nothing; the
  universal joint gives the forearm a small spin rate, so there it adds that
  much kinetic energy: the rigid answer moves by ≈ 6·ratio relative at worst
  (1.9e-8 with the default), linear in the ratio, far below the softness.
- **Soft closures.** MuJoCo's equality constraints are soft: with impedance
  d its solver reaches J·q̈ = a_ref + R(A + R)⁻¹(J·q̈_free − a_ref), R ∝ (1 − d)/d,
  not J·q̈ = a_ref. ``solimp = (0.9999, 0.9999, 0.001, 0.5, 2)`` pins d at
  mjMAXIMP = 0.9999, the stiffest MuJoCo allows, whatever the violation;
  ``solref = (2·timestep, 1)`` makes a_ref = −J̇·q̇ − b·ṙ − k·r a critically
  damped correction with time constant 2·timestep, the smallest MuJoCo
  accepts (``refsafe`` clamps anything smaller). At an exactly closed state
  the plate's ``qacc`` is then 2.4e-4 (median) to 1.1e-3 (worst of 1000)
  from the rigid ẍ, ∝ (1 − d). That error is a closure force error δf, which
  enters as M⁻¹Jᵀ·δf: M-orthogonal to every motion the closures allow. So
  d.qacc projected onto the mechanism is the rigid ẍ (to the axial inertia's
  1e-8), the loops strain by nanometres, and a run tracks the rigid model to
  nanometres, not to 1e-4.
- **Integrator.** RK4: ClosedLoopModel.step is RK4 too, and a 0.05 s
  feedforward run then agrees to 1.4 nm. ``implicitfast`` (here the same as
  semi-implicit ``Euler``: the model has no velocity-dependent passive or
  actuator forces to treat implicitly) is first order: 115 µm ≈ ẋ·dt/2 off
  at peak speed in the same run (its cost a step: docs/performance.md).
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..atomic import atomic_write_text
from ..errors import InvalidParameterError
from ..models.description import (
    PLATE_THICKNESS,
    ROD_RADIUS,
    _num,
    _vec,
    forearm_end_share,
    forearm_inertia,
    tree_configuration_names,
)
from ..robot.kinematics import leg_geometry
from ..robot.params import N_LEGS, R4Params

__all__ = ["AXIAL_INERTIA_RATIO", "CLOSURE_IMPEDANCE", "INTEGRATORS", "mjcf_string", "write_mjcf",
           "mujoco_joint_names"]

#: A thin rod's inertia about its own axis, as a fraction of its perpendicular
#: inertia (docs/model.md §2.2 says zero; MuJoCo needs a positive-definite inertia).
AXIAL_INERTIA_RATIO = 1e-6

#: Impedance d of the loop closures: mjMAXIMP, the stiffest MuJoCo allows.
CLOSURE_IMPEDANCE = 0.9999

#: MJCF integrator names accepted by :func:`mjcf_string`.
INTEGRATORS = ("RK4", "implicitfast", "implicit", "Euler")


def _visual(parent: ET.Element, name: str, kind: str, rgba: str, **attrs) -> ET.Element:
    """A visual-only geom: no collision (contype/conaffinity 0 from the default class), no mass."""
    return ET.SubElement(parent, "geom", {"name": name, "type": kind, "rgba": rgba, **attrs})


def mujoco_joint_names() -> list[str]:
    """The model's 15 joints in MuJoCo's order (bodies depth-first, joints as declared).

    Tests and :class:`MujocoR4` never rely on it: they map by name. It is
    the order of the keyframe's ``qpos`` that :func:`mjcf_string` writes.
    """
    names = []
    for i in range(N_LEGS):
        names += [f"leg{i}_motor", f"leg{i}_elbow_swing", f"leg{i}_elbow_tilt"]
    return names + ["plate_x", "plate_y", "plate_z"]


def _check_options(timestep, integrator, forearm, axial_inertia_ratio, solref_timeconst, impedance):
    if isinstance(timestep, bool) or not isinstance(timestep, (int, float)) or not (
        math.isfinite(timestep) and 0 < timestep <= 0.01
    ):
        raise InvalidParameterError(f"timestep must be a number in (0, 0.01] [s], got {timestep!r}", "timestep")
    if integrator not in INTEGRATORS:
        raise InvalidParameterError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}", "integrator")
    forearm_end_share(forearm)  # raises for a bad value
    if not (math.isfinite(axial_inertia_ratio) and 0 < axial_inertia_ratio <= 1):
        raise InvalidParameterError(
            f"axial_inertia_ratio must be in (0, 1] (MuJoCo needs a positive inertia), got {axial_inertia_ratio!r}",
            "axial_inertia_ratio",
        )
    if solref_timeconst is not None and not (math.isfinite(solref_timeconst) and solref_timeconst > 0):
        raise InvalidParameterError(f"solref_timeconst must be > 0 [s], got {solref_timeconst!r}", "solref_timeconst")
    if not (math.isfinite(impedance) and 0 < impedance < 1):
        raise InvalidParameterError(f"impedance must be in (0, 1), got {impedance!r}", "impedance")


def mjcf_string(
    params: R4Params | None = None,
    timestep: float = 1e-4,
    gravity: bool = True,
    *,
    integrator: str = "RK4",
    forearm: str = "rod",
    axial_inertia_ratio: float = AXIAL_INERTIA_RATIO,
    solref_timeconst: float | None = None,
    impedance: float = CLOSURE_IMPEDANCE,
) -> str:
    """The MJCF of the R4 for ``params`` (see the module docstring). Plain XML: needs no MuJoCo.

    Args:
        params: the robot (default: the paper's); per-leg geometric errors are
            built in, as in the URDF.
        timestep: MuJoCo's ``<option timestep>`` [s].
        gravity: gravity (0, 0, −params.gravity) [m/s²] or none.
        integrator: ``RK4`` (default), ``implicitfast``, ``implicit`` or ``Euler``.
        forearm: ``"rod"`` (uniform thin rods) or ``"dumbbell"``, as ClosedLoopModel.
        axial_inertia_ratio: the rods' inertia about their own axis over their
            perpendicular inertia (MuJoCo needs it > 0; docs/model.md §2.2 says 0).
        solref_timeconst: closure time constant [s] (default 2·timestep, the
            smallest MuJoCo accepts); damping ratio 1.
        impedance: closure impedance d (solimp dmin = dmax); MuJoCo clamps it
            to at most 0.9999.
    """
    from ..models.tree import assemble_tree

    params = params if params is not None else R4Params()
    _check_options(timestep, integrator, forearm, axial_inertia_ratio, solref_timeconst, impedance)
    g = leg_geometry(params)
    timeconst = 2.0 * timestep if solref_timeconst is None else solref_timeconst
    li_all, Li, w = g.arm_lengths, params.forearm_length, params.parallelogram_width
    m_arm, m_fa = params.arm_mass, params.forearm_mass

    root = ET.Element("mujoco", model="r4")
    root.append(ET.Comment(
        " Generated by r4pin.mjcf from R4Params; do not edit by hand. SI units. Same mechanism as "
        "r4pin.ClosedLoopModel (docs/model.md section 2); see r4pin/mjcf.py for the modelling choices. "))
    ET.SubElement(root, "compiler", angle="radian", autolimits="true", inertiafromgeom="false")
    option = ET.SubElement(root, "option", timestep=_num(timestep), integrator=integrator,
                           gravity=_vec((0, 0, -params.gravity if gravity else 0.0)),
                           solver="Newton", iterations="100", tolerance="1e-12")
    ET.SubElement(option, "flag", contact="disable")
    ET.SubElement(root, "size", memory="1M")
    ET.SubElement(root, "statistic", center=_vec((0, 0, -0.3)), extent="0.9")

    default = ET.SubElement(root, "default")
    ET.SubElement(default, "geom", contype="0", conaffinity="0", group="1", mass="0")
    ET.SubElement(default, "joint", damping="0", armature="0", frictionloss="0", limited="false")
    ET.SubElement(default, "site", size="0.004", group="2", rgba="1 0 0 1")
    eq_default = ET.SubElement(ET.SubElement(default, "default", {"class": "closure"}), "equality")
    eq_default.set("solref", _vec((timeconst, 1.0)))
    eq_default.set("solimp", _vec((impedance, impedance, 0.001, 0.5, 2.0)))

    dark, blue, orange, grey = "0.2 0.2 0.22 1", "0.2 0.35 0.75 1", "0.95 0.55 0.15 1", "0.6 0.6 0.65 1"
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", name="top", pos="0 0 1.5", dir="0 0 -1", directional="true")
    _visual(world, "base_plate", "cylinder", dark, size=_vec((params.base_radius + 0.04, 0.01)),
            pos=_vec((0, 0, 0.06)))
    for i in range(N_LEGS):
        a = params.leg_azimuths[i]
        quat = (math.cos(a / 2), 0.0, 0.0, math.sin(a / 2))
        _visual(world, f"leg{i}_motor_housing", "box", dark, size="0.03 0.04 0.03",
                pos=_vec(g.shoulders[i] + (0, 0, 0.02)), quat=_vec(quat))

    for i in range(N_LEGS):
        li, p = float(li_all[i]), f"leg{i}_"
        a = params.leg_azimuths[i]
        arm = ET.SubElement(world, "body", name=p + "arm", pos=_vec(g.shoulders[i]),
                            quat=_vec((math.cos(a / 2), 0.0, 0.0, math.sin(a / 2))))
        ET.SubElement(arm, "joint", name=p + "motor", type="hinge", axis="0 1 0",
                      armature=_num(params.actuator_inertia))
        i_arm = m_arm * li**2 / 12  # uniform rod along x, about its centre
        ET.SubElement(arm, "inertial", pos=_vec((li / 2, 0, 0)), mass=_num(m_arm),
                      diaginertia=_vec((axial_inertia_ratio * i_arm, i_arm, i_arm)))
        _visual(arm, p + "arm", "capsule", blue, fromto=_vec((0, 0, 0, li, 0, 0)), size="0.01")
        _visual(arm, p + "elbow_bar", "cylinder", blue, size=_vec((0.006, w / 2 + 0.005)),
                pos=_vec((li, 0, 0)), quat=_vec((math.cos(math.pi / 4), math.sin(math.pi / 4), 0, 0)))

        fa = ET.SubElement(arm, "body", name=p + "forearm", pos=_vec((li, 0, 0)))
        ET.SubElement(fa, "joint", name=p + "elbow_swing", type="hinge", axis="0 1 0")
        ET.SubElement(fa, "joint", name=p + "elbow_tilt", type="hinge", axis="1 0 0")
        i_perp = forearm_inertia(params, forearm)
        ET.SubElement(fa, "inertial", pos=_vec((0, 0, -Li / 2)), mass=_num(m_fa),
                      diaginertia=_vec((i_perp, i_perp, axial_inertia_ratio * i_perp)))
        # the two rods of the parallelogram, drawn at ±w/2 along the forearm frame's y axis
        # (= t_i at zero tilt; the real rods stay along t_i, see urdf/r4_description/README.md)
        for side, y in (("a", 0.5 * w), ("b", -0.5 * w)):
            _visual(fa, f"{p}rod_{side}", "cylinder", orange, size=_num(ROD_RADIUS),
                    fromto=_vec((0, y, 0, 0, y, -Li)))
        ET.SubElement(fa, "site", name=p + "forearm_tip", pos=_vec((0, 0, -Li)))

    plate = ET.SubElement(world, "body", name="plate")
    for name, axis in (("plate_x", "1 0 0"), ("plate_y", "0 1 0"), ("plate_z", "0 0 1")):
        ET.SubElement(plate, "joint", name=name, type="slide", axis=axis)
    r, h, m = params.plate_radius, PLATE_THICKNESS, params.plate_mass
    i_rad = m * (3 * r * r + h * h) / 12
    ET.SubElement(plate, "inertial", pos="0 0 0", mass=_num(m), diaginertia=_vec((i_rad, i_rad, m * r * r / 2)))
    _visual(plate, "plate", "cylinder", grey, size=_vec((r, h / 2)))
    for i in range(N_LEGS):
        ET.SubElement(plate, "site", name=f"leg{i}_plate_anchor", pos=_vec(g.plate_offsets[i]))

    equality = ET.SubElement(root, "equality")
    for i in range(N_LEGS):
        ET.SubElement(equality, "connect", {"name": f"leg{i}", "class": "closure",
                                            "site1": f"leg{i}_forearm_tip", "site2": f"leg{i}_plate_anchor"})

    actuator = ET.SubElement(root, "actuator")
    lim = params.torque_limit
    for i in range(N_LEGS):
        ET.SubElement(actuator, "motor", name=f"leg{i}_motor", joint=f"leg{i}_motor", gear="1",
                      ctrllimited="true", ctrlrange=_vec((-lim, lim)))

    # keyframe "home": the assembled state at rest, with the torques that hold it
    q_r = assemble_tree(params, np.array(params.home))
    by_name = dict(zip(tree_configuration_names(), q_r, strict=True))
    qpos = [round(float(by_name[n]), 15) for n in mujoco_joint_names()]
    ctrl = _holding_torque(params, forearm) if gravity else np.zeros(N_LEGS)
    keyframe = ET.SubElement(root, "keyframe")
    ET.SubElement(keyframe, "key", name="home", time="0", qpos=_vec(qpos), qvel=_vec(np.zeros(len(qpos))),
                  ctrl=_vec(np.round(ctrl, 12)))

    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"


def _holding_torque(params: R4Params, forearm: str) -> np.ndarray:
    """Minimum-norm torques [N·m] (4,) that hold the plate at rest at home, gravity on (rigid model)."""
    from ..models.closed_loop import ClosedLoopModel

    model = ClosedLoopModel(params, gravity=True, forearm=forearm)
    return model.inverse_dynamics(np.array(params.home), np.zeros(3), np.zeros(3))


def write_mjcf(path: str | os.PathLike, params: R4Params | None = None, **options) -> Path:
    """Write :func:`mjcf_string` to ``path`` atomically; ``options`` are its keyword arguments."""
    from ..paths import output_target

    path = output_target(path, "path")
    atomic_write_text(path, mjcf_string(params, **options))
    return path

