"""r4pin.load() + Pinocchio's constraintDynamics against ClosedLoopModel, from the installed wheel.

Exact equality is the claim, not a tolerance: the loaded model is built by Pinocchio's URDF parser from the
shipped file (ClosedLoopModel from the same text generated in memory), its armature comes from the SRDF's rotor
parameters through pinocchio.loadRotorParameters (0.003·1² = 0.003 exactly, ClosedLoopModel sets 0.003), the
closures are the same RigidConstraintModels and the solver settings the model's own: the same floating-point
operations on the same numbers.
"""

import numpy as np
import pinocchio as pin

import r4pin
from r4pin import r4_description

robot = r4pin.load()
assert "site-packages" in r4_description.URDF_PATH, r4_description.URDF_PATH
model = r4pin.ClosedLoopModel()
rng = np.random.default_rng(14)
cdatas = pin.StdVec_RigidConstraintData()
for cm in robot.constraint_models:
    cdatas.append(cm.createData())
pin.initConstraintDynamics(robot.model, robot.data, robot.constraint_models, cdatas)
motors = [robot.model.idx_vs[robot.model.getJointId(f"leg{i}_motor")] for i in range(4)]
for _ in range(20):
    r, phi = 0.3 * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
    x = np.array([r * np.cos(phi), r * np.sin(phi), rng.uniform(-0.6, -0.5)])
    xd, tau = rng.normal(0, 2, 3), rng.normal(0, 20, 4)
    tree = model.assemble(x, xd)
    tau_tree = np.zeros(robot.model.nv)
    tau_tree[motors] = tau
    a = pin.constraintDynamics(robot.model, robot.data, tree.q, tree.v, tau_tree, robot.constraint_models, cdatas,
                               robot.proximal_settings)
    ref = model.forward_dynamics(x, xd, tau, full_output=True).tree_acceleration
    assert np.array_equal(a, ref), np.abs(a - ref).max()
print(f"20 random states: constraintDynamics on r4pin.load() == ClosedLoopModel bit for bit; "
      f"home q0 {np.round(robot.q0[-3:], 3)}, armature {robot.model.armature[motors]}")
