"""Named layout of a controller's per-run state: one float array that the compiled laws update in place.

Every built-in controller keeps its state in ``Controller.state`` (a (SIZE,)
float64 array, zeroed by ``reset()``), laid out as below. The Cartesian laws
use the first three entries of INTEGRAL and PREV_ERROR, JointPID all four.
"""

#: [0:3] the newest plate estimate x_m,k = FK(q_m,k) [m]; [3:6] the one before
EST, EST_PREV = 0, 3
#: how many estimates are held (0, 1, 2): the FK warm start extrapolates from them
HELD = 6
#: [7:11] the integral of the error, Ts·Σ_{j≤k} e_j [m·s] (JointPID: [rad·s])
INTEGRAL = 7
#: [11:15] the previous error e_{k−1} [m] (JointPID: [rad]); HAS_PREV_ERROR is 1 once there is one
PREV_ERROR, HAS_PREV_ERROR = 11, 15
#: [16:19] the previous plate estimate (computed torque's velocity); HAS_PREV_X is 1 once there is one
PREV_X, HAS_PREV_X = 16, 19
#: the internal preload λ [N·m] of the previous sample's torque split (NaN before the first; r4pin.distribution)
LAMBDA = 20
#: length of the state array
SIZE = 21
