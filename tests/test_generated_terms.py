"""The generated tree terms (r4pin.models.tree_terms, tools/codegen) against Pinocchio's numerical algorithms.

References: ClosedLoopModel.task_space_terms (Pinocchio's crba, rnea and
computeGeneralizedGravity through NumPy) at assembled states, and pin.crba / pin.rnea
directly at arbitrary inputs on models whose numbers were changed after parsing.

Tolerance. The generated code evaluates the same algorithms as Pinocchio's compiled
library, in double precision but in another operation order (CppAD's optimiser
shares subexpressions; the projections are summed in another order). Forward error
analysis of sums of products bounds each result's error by about n·u times the sum
of the absolute values of what it adds up (u = 2⁻⁵³ ≈ 1.1e-16), with n the length
of the longest chain of dependent operations: at most 4 bodies deep, a 6-D spatial
transform (≤ 10 terms) per body and joint, then two 15-term projections, so
n·u ≲ 1e-14 for each of the two evaluations. That absolute-value scale is taken as
|S|ᵀ·|M_t|·|S| for M and |S|ᵀ·(|M_t|·|a₀| + |C·v| + |g|) for h (all well conditioned in
the workspace), and 1e-12 of it leaves a margin of about 50 over both errors.
"""

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from conftest import workspace_points

import r4pin
from r4pin import InvalidInputError, ModelFileError, R4Params
from r4pin.models.description import tree_configuration_names, urdf_string
from r4pin.models.description_parallelogram import parallelogram_urdf_string
from r4pin.models.tree_terms import N_PARAMETERS, model_parameters, r4_topology_mismatch, reduced_terms

RTOL = 1e-12  # of the absolute-value scale: see the module docstring
LEG_ERRORS = R4Params(leg_arm_length_errors=(1e-3, -1e-3, 5e-4, 0.0),
                      leg_shoulder_errors=((0.0, 1e-3, 0.0), (0.0, 0.0, -5e-4), (0.0, 0.0, 0.0), (5e-4, 0.0, 0.0)))
UPPER = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def generated(p, q, v, s, a0):
    """(M (3, 3), h (3,)) from the generated kernel for parameters p."""
    out = np.empty(9)
    reduced_terms(p, q, trig(q), v, np.ascontiguousarray(s), a0, out)
    m = np.empty((3, 3))
    for k, (i, j) in enumerate(UPPER):
        m[i, j] = m[j, i] = out[k]
    return m, out[6:]


def trig(q):
    """The kernel's cs input: (cos q_j, sin q_j) of every joint (rows of the prismatic joints unread)."""
    return np.ascontiguousarray(np.stack([np.cos(q), np.sin(q)], axis=1))


def tree_mass(model, data, q):
    m = pin.crba(model, data, q)
    return np.triu(m) + np.triu(m, 1).T


def scales(model, data, q, v, s, a0):
    """The absolute-value scales of M and h the tolerance is relative to (module docstring)."""
    m_t = np.abs(tree_mass(model, data, q))
    g = pin.computeGeneralizedGravity(model, data, q)
    cv = pin.rnea(model, data, q, v, np.zeros(model.nv)) - g
    return np.abs(s).T @ m_t @ np.abs(s), np.abs(s).T @ (m_t @ np.abs(a0) + np.abs(cv) + np.abs(g))


def basis_and_drift(plant: r4pin.ClosedLoopModel, tree: r4pin.TreeState):
    """S (15, 3) and a₀ (15,) from the public constraint Jacobian and drift: S[dep] = −J_dep⁻¹·J_plate,
    a₀[dep] = −J_dep⁻¹·γ (a small helper on the public API; see the report's "needs from the core")."""
    idx = [plant.model.idx_vs[plant.model.getJointId(n)] for n in tree_configuration_names()]
    dep, plate = idx[:-3], idx[-3:]
    jac = plant.constraint_jacobian(tree.q)
    gamma = plant.constraint_drift(tree.q, tree.v)
    s = np.zeros((plant.model.nv, 3))
    s[plate] = np.eye(3)
    s[dep] = -np.linalg.solve(jac[:, dep], jac[:, plate])
    a0 = np.zeros(plant.model.nv)
    a0[dep] = -np.linalg.solve(jac[:, dep], gamma)
    return s, a0


def plate_states(rng, n, max_speed=3.0):
    """n workspace positions and velocities of uniform direction and magnitude up to max_speed [m/s]."""
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    return workspace_points(rng, n), direction * rng.uniform(0.0, max_speed, (n, 1))


@pytest.mark.parametrize("params, forearm, gravity, n", [
    (R4Params(), "rod", True, 1000),
    (R4Params(), "rod", False, 250),
    (R4Params(), "dumbbell", True, 250),
    (LEG_ERRORS, "rod", True, 250),
], ids=["rod", "rod-no-gravity", "dumbbell", "leg-errors"])
def test_generated_terms_equal_task_space_terms(params, forearm, gravity, n, rng):
    plant = r4pin.ClosedLoopModel(params, gravity=gravity, forearm=forearm)
    p, data = model_parameters(plant.model), plant.model.createData()
    worst = 0.0
    for x, xd in zip(*plate_states(rng, n), strict=True):
        tree = plant.assemble(x, xd)
        s, a0 = basis_and_drift(plant, tree)
        m, h = generated(p, tree.q, tree.v, s, a0)
        ref = plant.task_space_terms(x, xd)
        scale_m, scale_h = scales(plant.model, data, tree.q, tree.v, s, a0)
        worst = max(worst, np.max(np.abs(m - ref.mass) / scale_m), np.max(np.abs(h - ref.bias - ref.gravity) / scale_h))
    assert worst < RTOL


def random_parameters(model: pin.Model, rng) -> pin.Model:
    """A copy of ``model`` with every number the generated code reads replaced at random: joint
    placements (random rotations and translations), inertias (mass, lever, full rotational
    inertia), armature and gravity."""
    new = pin.Model(model)
    for j in range(1, new.njoints):
        rotation = pin.exp3(rng.normal(size=3))
        new.jointPlacements[j] = pin.SE3(rotation, rng.uniform(-0.3, 0.3, 3))
        a = rng.normal(size=(3, 3)) * 0.01
        new.inertias[j] = pin.Inertia(rng.uniform(0.1, 2.0), rng.uniform(-0.2, 0.2, 3), a @ a.T + 1e-4 * np.eye(3))
    new.armature = rng.uniform(0.0, 0.01, new.nv)
    new.gravity.linear = rng.uniform(-10.0, 10.0, 3)
    return new


def reference(model, q, v, s, a0):
    """(Sᵀ·crba·S, Sᵀ·rnea) by Pinocchio."""
    data = model.createData()
    return s.T @ tree_mass(model, data, q) @ s, s.T @ pin.rnea(model, data, q, v, a0)


def assert_matches_pinocchio(model, q, v, s, a0):
    m, h = generated(model_parameters(model), q, v, s, a0)
    m_ref, h_ref = reference(model, q, v, s, a0)
    scale_m, scale_h = scales(model, model.createData(), q, v, s, a0)
    assert np.max(np.abs(m - m_ref) / scale_m) < RTOL
    assert np.max(np.abs(h - h_ref) / scale_h) < RTOL
    return m, h


def arbitrary_inputs(model, rng):
    """Tree q, v and an S, a₀ that need not belong to any assembled state."""
    return (rng.uniform(-np.pi, np.pi, model.nq), rng.normal(size=model.nv), rng.normal(size=(model.nv, 3)),
            rng.normal(size=model.nv))


def test_every_parameter_is_read_at_run_time(rng):
    base = r4pin.ClosedLoopModel(R4Params()).model
    for _ in range(20):
        model = random_parameters(base, rng)
        assert_matches_pinocchio(model, *arbitrary_inputs(model, rng))


@pytest.mark.parametrize("change", ["heavier plate", "forearm inertia", "moved joint", "armature", "gravity"])
def test_a_changed_model_changes_the_terms_as_pinocchio_does(change, rng):
    plant = r4pin.ClosedLoopModel(R4Params())
    tree = plant.assemble(np.array([0.05, -0.1, -0.55]), np.array([1.0, -2.0, 0.5]))
    s, a0 = basis_and_drift(plant, tree)
    model = pin.Model(plant.model)
    joint = model.getJointId
    if change == "heavier plate":
        old = model.inertias[joint("plate_z")]
        model.inertias[joint("plate_z")] = pin.Inertia(3.0 * old.mass, old.lever, old.inertia)
    elif change == "forearm inertia":
        old = model.inertias[joint("leg2_elbow_tilt")]
        model.inertias[joint("leg2_elbow_tilt")] = pin.Inertia(old.mass, old.lever + 0.01,
                                                               old.inertia + [[0, 1e-3, 0], [1e-3, 0, 0], [0, 0, 0]])
    elif change == "moved joint":
        old = model.jointPlacements[joint("leg1_motor")]
        model.jointPlacements[joint("leg1_motor")] = pin.SE3(old.rotation @ pin.exp3(np.array([0.0, 0.1, 0.0])),
                                                             old.translation + [0.01, -0.02, 0.0])
    elif change == "armature":
        model.armature = model.armature * 2.0 + 1e-4
    else:
        model.gravity.linear = np.array([1.0, 0.0, -9.0])
    m, h = assert_matches_pinocchio(model, tree.q, tree.v, s, a0)
    m0, h0 = generated(model_parameters(plant.model), tree.q, tree.v, s, a0)
    assert np.max(np.abs(np.concatenate([(m - m0).ravel(), h - h0]))) > 1e-6  # the change is seen


def test_the_python_source_is_the_compiled_function(rng):
    """The generated function run as plain Python (as under NUMBA_DISABLE_JIT) gives the compiled results
    (its source compiled by LLVM, r4pin.models._straight_line) up to rounding: the same operations in the same
    order, except that the compiled code may fuse a multiply and an add (fastmath "contract", an FMA rounded
    once). Each result then differs by at most the rounding bound of the module docstring (n·u of its
    absolute-value scale, n·u ≲ 1e-14): RTOL of the scale."""
    from r4pin._generated import r4_tree_terms

    model = r4pin.ClosedLoopModel(R4Params()).model
    data = model.createData()
    p = model_parameters(model)
    for _ in range(20):
        q, v, s, a0 = arbitrary_inputs(model, rng)
        cs = trig(q)
        compiled, python = np.empty(9), np.empty(9)
        reduced_terms(p, q, cs, v, s, a0, compiled)
        r4_tree_terms.reduced_terms.py_func(p, q, cs, v, s, a0, python)
        scale_m, scale_h = scales(model, data, q, v, s, a0)
        scale = np.concatenate([[scale_m[i, j] for i, j in UPPER], scale_h])
        assert np.all(np.abs(python - compiled) <= RTOL * scale)


def test_parameter_vector():
    model = r4pin.ClosedLoopModel(R4Params()).model
    p = model_parameters(model)
    assert p.shape == (N_PARAMETERS,) and np.all(np.isfinite(p))
    # its tail is the armature (rotor inertia on the motors) and gravity, in the model's units
    np.testing.assert_array_equal(p[-3:], [0.0, 0.0, -R4Params().gravity])
    np.testing.assert_array_equal(p[-3 - model.nv:-3], model.armature)


@pytest.mark.parametrize("params, forearm", [(R4Params(), "rod"), (R4Params(), "dumbbell"), (LEG_ERRORS, "rod")])
def test_r4_urdf_has_the_generated_topology(params, forearm):
    assert r4_topology_mismatch(pin.buildModelFromXML(urdf_string(params, forearm))) is None


def edited_urdf(edit) -> str:
    root = ET.fromstring(urdf_string())
    edit({j.get("name"): j for j in root.iter("joint")})
    return ET.tostring(root, encoding="unicode")


def reordered(model: pin.Model) -> pin.Model:
    """The same joints, names and numbers with the plate's chain added before the legs."""
    new = pin.Model()
    order = [13, 14, 15] + list(range(1, 13))
    ids = {0: 0}
    for j in order:
        ids[j] = new.addJoint(ids[model.parents[j]], model.joints[j], model.jointPlacements[j], model.names[j])
        new.appendBodyToJoint(ids[j], model.inertias[j], pin.SE3.Identity())
    return new


def _axis(joints, name, xyz):
    joints[name].find("axis").set("xyz", xyz)


def _revolute_plate(joints):
    joints["plate_z"].set("type", "revolute")


@pytest.mark.parametrize("model, what", [
    (lambda: pin.buildModelFromXML(parallelogram_urdf_string()), "joints"),
    (lambda: pin.buildModelFromXML(edited_urdf(lambda j: _axis(j, "leg2_elbow_tilt", "0 0 1"))), "JointModelRZ"),
    (lambda: pin.buildModelFromXML(edited_urdf(_revolute_plate)), "JointModelRZ"),
    (lambda: reordered(pin.buildModelFromXML(urdf_string())), "'plate_x'"),
], ids=["parallelogram", "axis-changed", "type-changed", "reordered"])
def test_another_topology_is_detected(model, what):
    model = model()
    sentence = r4_topology_mismatch(model)
    assert isinstance(sentence, str) and what in sentence
    with pytest.raises(ModelFileError, match="do not apply"):
        model_parameters(model)


def test_bad_arguments():
    with pytest.raises(InvalidInputError, match="pinocchio.Model"):
        r4_topology_mismatch("r4.urdf")
    model = pin.buildModelFromXML(urdf_string())
    model.gravity = pin.Motion(np.array([0.0, 0.0, -9.81]), np.array([0.0, 0.0, 1.0]))
    with pytest.raises(InvalidInputError, match="angular"):
        model_parameters(model)


def test_rotor_inertia_enters_as_pinocchio_armature(rng):
    """The closed-loop model's Iact (model.armature on the motors) adds exactly Sᵀ·diag(armature)·S to M and
    Sᵀ·(armature ∘ a₀) to h: Pinocchio 4.1's crba and rnea both include model.armature."""
    plant = r4pin.ClosedLoopModel(R4Params())
    assert np.count_nonzero(plant.model.armature) == 4
    bare = pin.Model(plant.model)
    bare.armature = np.zeros(bare.nv)
    q, v, s, a0 = arbitrary_inputs(plant.model, rng)
    m, h = generated(model_parameters(plant.model), q, v, s, a0)
    m0, h0 = generated(model_parameters(bare), q, v, s, a0)
    arm = plant.model.armature
    scale_m, scale_h = scales(plant.model, plant.model.createData(), q, v, s, a0)
    assert np.max(np.abs(m - m0 - s.T @ np.diag(arm) @ s) / scale_m) < RTOL
    assert np.max(np.abs(h - h0 - s.T @ (arm * a0)) / scale_h) < RTOL
