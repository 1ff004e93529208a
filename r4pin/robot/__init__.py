"""The robot: its parameters (:mod:`.params`), the leg maths every model and controller shares (:mod:`.legs`,
which exports the leg modules' names: inverse kinematics, the Jacobian rows, the tree's angles, one compiled
kernel per leg in :mod:`.leg_kernel`, the four legs in :mod:`.leg_batch`, forward kinematics in :mod:`.leg_forward`,
the numbers they index by in :mod:`.leg_constants`) and the closed-form kinematics of the plate
(:mod:`.kinematics`). It may import only r4pin's base modules (errors, paths, atomic, _validate, _reading,
_sym3); everything else in r4pin may import it.
"""

__all__: list[str] = []
