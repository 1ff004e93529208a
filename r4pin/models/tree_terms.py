"""The R4 tree's plate-coordinate dynamics terms as generated straight-line code.

:func:`reduced_terms` (r4pin/_generated/r4_tree_terms.py, made by tools/codegen) is
Pinocchio's own ``crba`` and ``rnea`` traced on r4pin's URDF tree and projected on
the plate coordinates: for a velocity basis S (v = S·ẋ, 15×3) and a₀ = Ṡ·ẋ (the
tree acceleration at ẍ = 0),

    M = Sᵀ·M_t(q)·S,    h = Sᵀ·rnea(q, v, a₀)   (armature and gravity included),

so that M·ẍ + h = Jmᵀ·τ is the closed-loop plant's reduced equation (see
:mod:`r4pin.models.closed_loop`). Only the tree's topology is baked into the code; every
number it uses comes from the parameter vector :func:`model_parameters` reads off a
parsed ``pin.Model`` at run time. :func:`r4_topology_mismatch` says whether a model
has the topology the code was generated for.

A joint angle enters Pinocchio's revolute joints only through its cosine and sine,
and the code takes those as an input, cs (nq, 2) = (cos q_j, sin q_j): r4pin's
closed-form legs give them without computing an angle (rows CS_ROWS are read; the
plate's prismatic coordinates do not enter the terms, so no row of q is read:
Q_ROWS is empty). Call it from numba or Python with float64 arrays::

    p = model_parameters(model)                 # once per model
    cs = np.stack([np.cos(q), np.sin(q)], axis=1)
    out = np.empty(9)
    reduced_terms(p, q, cs, v, s, a0, out)      # out = [M00, M01, M02, M11, M12, M22, h0, h1, h2]
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .._generated.r4_tree_terms import (
    ARMATURE,
    CS_ROWS,
    GRAVITY,
    JOINTS,
    N_PARAMETERS,
    NQ,
    NV,
    PARAMETERS_PER_JOINT,
    Q_ROWS,
)
from ..errors import InvalidInputError, ModelFileError
from .compiled_terms import reduced_terms

__all__ = ["reduced_terms", "model_parameters", "r4_topology_mismatch", "N_PARAMETERS", "JOINTS", "Q_ROWS", "CS_ROWS",
           "PARAMETERS_PER_JOINT"]


def r4_topology_mismatch(model: pin.Model) -> str | None:
    """None if ``model`` has the topology :func:`reduced_terms` was generated for (joint
    names, types and parents in this order, nq = nv = 15, no mimic joints), else a
    sentence saying the first thing that differs."""
    if not isinstance(model, pin.Model):
        raise InvalidInputError(f"model must be a pinocchio.Model, got {type(model).__name__}")
    if model.njoints - 1 != len(JOINTS):
        return (f"the model has {model.njoints - 1} joints, the generated code is for the {len(JOINTS)} joints "
                f"{[j[0] for j in JOINTS]}")
    for j, (name, kind, parent, idx_q, idx_v) in enumerate(JOINTS, start=1):
        found = (model.names[j], model.joints[j].shortname(), int(model.parents[j]), int(model.idx_qs[j]),
                 int(model.idx_vs[j]))
        if found != (name, kind, parent, idx_q, idx_v):
            return (f"joint {j} is {found[0]!r} ({found[1]}, parent {found[2]}, idx_q {found[3]}, idx_v {found[4]}); "
                    f"the generated code expects {name!r} ({kind}, parent {parent}, idx_q {idx_q}, idx_v {idx_v})")
    if (model.nq, model.nv) != (NQ, NV):
        return f"the model has nq = {model.nq}, nv = {model.nv}; the generated code is for nq = {NQ}, nv = {NV}"
    if len(model.mimicking_joints):
        return f"the model has mimic joints {list(model.mimicking_joints)}; the generated code has none"
    return None


def model_parameters(model: pin.Model) -> np.ndarray:
    """The parameter vector p (N_PARAMETERS,) of :func:`reduced_terms`, read from ``model``.

    Layout (the generator's, tools/codegen/generate_tree_terms.cpp): for each joint
    j = 1 .. 15, PARAMETERS_PER_JOINT = 22 numbers: ``jointPlacements[j]`` rotation
    (9, row-major) and translation (3) [m]; ``inertias[j]`` mass (1) [kg], lever (3)
    [m] and rotational inertia about the centre of mass (6: Ixx, Iyx, Iyy, Izx, Izy,
    Izz) [kg·m²]; then ``armature`` (15) [kg·m², kg]; then ``gravity.linear`` (3) [m/s²].

    Raises ModelFileError if the model's topology is not the generated code's, and
    InvalidInputError if its gravity has an angular part (the code assumes none).
    """
    mismatch = r4_topology_mismatch(model)
    if mismatch is not None:
        raise ModelFileError(f"the generated R4 tree terms do not apply to this model: {mismatch}")
    if np.any(model.gravity.angular != 0.0):
        raise InvalidInputError(f"model.gravity must be purely linear, got angular part {model.gravity.angular}")
    p = np.empty(N_PARAMETERS)
    k = 0
    placements, inertias = model.jointPlacements, model.inertias
    for j in range(1, model.njoints):
        placement, inertia = placements[j], inertias[j]
        rot = inertia.inertia
        p[k:k + 9] = placement.rotation.ravel()
        p[k + 9:k + 12] = placement.translation
        p[k + 12] = inertia.mass
        p[k + 13:k + 16] = inertia.lever
        p[k + 16:k + 22] = rot[0, 0], rot[1, 0], rot[1, 1], rot[2, 0], rot[2, 1], rot[2, 2]
        k += PARAMETERS_PER_JOINT
    p[ARMATURE:ARMATURE + model.nv] = model.armature
    p[GRAVITY:GRAVITY + 3] = model.gravity.linear
    return p
