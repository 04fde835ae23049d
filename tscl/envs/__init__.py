"""Task suites: named sets of tasks with a batched environment interface."""

from tscl.envs.suite import Suite, VecEnv, get_suite, suite_names

__all__ = ["Suite", "VecEnv", "get_suite", "suite_names"]
