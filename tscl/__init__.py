"""tscl: teacher-student curriculum learning for reinforcement learning."""

__version__ = "0.1.0"

# Bump when a code change changes results: it is part of every job id (tscl/experiments/spec.py), so rows
# of older code are never mixed with new ones. What each version changed: docs/store.md.
ALGORITHM_VERSION = 3
