"""Desired plate trajectories with exact velocities and accelerations."""

from .base import G, Trajectory, TrajectorySample
from .pick_and_place import PickAndPlace, QuinticMove, quintic
from .spiral import Spiral

__all__ = ["G", "Trajectory", "TrajectorySample", "Spiral", "QuinticMove", "PickAndPlace", "quintic"]
