"""A user-defined controller in a few lines: PD computed torque, no integral.

Run: python examples/custom_controller.py (installed: python -m r4pin.examples.custom_controller)
"""

import numpy as np

import r4pin
from r4pin.control import Controller


class PDComputedTorque(Controller):
    """Γ = Hᵀ·(M(x_m)·(ẍ_d + Kp·e + Kd·ė) + c + g), e = x_d − x_m; gains in 1/s², 1/s."""

    def __init__(self, model, kp=24000.0, kd=300.0):
        super().__init__(model.params)
        self.model, self.kp, self.kd = model, kp, kd
        self.reset()

    def reset(self):
        super().reset()
        self.x_prev = None

    def compute(self, t, q_measured, reference):
        est = self.measure(q_measured)  # x_m = FK(q_m), Jm and H at x_m
        xdot = np.zeros(3) if self.x_prev is None else (est.x - self.x_prev) / self.sample_time
        self.x_prev = est.x
        acc = reference.acceleration + self.kp * (reference.position - est.x) + self.kd * (reference.velocity - xdot)
        terms = self.model.task_space_terms(est.x, xdot)
        return self.distribute(terms.mass @ acc + terms.bias + terms.gravity, est)


if __name__ == "__main__":
    params = r4pin.R4Params()
    plant = r4pin.SimplifiedModel(params, itot=params.itot_table2)  # the robot: Table 2's Itot
    move = r4pin.QuinticMove(params.home, (0.1, -0.1, -0.55), move_time=0.07)
    controller = PDComputedTorque(r4pin.SimplifiedModel(params))  # the model: the paper's Itot
    print(r4pin.metrics(r4pin.simulate(move, controller, plant, duration=0.1)).table())
