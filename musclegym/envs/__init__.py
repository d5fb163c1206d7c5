"""The musclegym environments: a generic muscle-body base and the Babble, Pose, Reach tasks."""
from musclegym.envs.babble import BabbleEnv
from musclegym.envs.base import MuscleEnv
from musclegym.envs.pose import PoseEnv
from musclegym.envs.reach import ReachEnv

__all__ = ["MuscleEnv", "BabbleEnv", "PoseEnv", "ReachEnv"]
