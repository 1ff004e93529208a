"""Reading and writing the robot: the shipped description folders loaded as ``pinocchio.RobotWrapper``
(:mod:`.loaders`, their paths in :mod:`.r4_description` and :mod:`.r4_parallelogram_description`), the
export of a parameter set's descriptions (:mod:`.export`) and the MJCF for MuJoCo with its cross-check
(:mod:`.mjcf`: the XML written by :mod:`.mjcf_writer`, loaded into MuJoCo by :mod:`.mujoco_r4`). It may
import the base modules, :mod:`r4pin.robot`, :mod:`r4pin.models`, :mod:`r4pin.trajectories`,
:mod:`r4pin.control` and :mod:`r4pin.simulation`.
"""

__all__: list[str] = []
