"""The dynamic models of the R4 and what they share: the plant interface (:mod:`.plant`), the fixed-step
integrators, the paper's simplified model (:mod:`.simplified`), the closed-loop rigid-body model
(:mod:`.closed_loop` with its fast paths :mod:`.closed_loop_fast` and the motor :mod:`.friction`, on the tree
of :mod:`.tree`, its description :mod:`.description`, the generated terms :mod:`.tree_terms` /
:mod:`.tree_dynamics`, the loop closure :mod:`.loop_model`) and the planar-parallelogram variant
(:mod:`.parallelogram`, its states and results :mod:`.parallelogram_states`, :mod:`.description_parallelogram`).
It may import the base modules and :mod:`r4pin.robot`.
"""

__all__: list[str] = []
