"""tscl: teacher-student curriculum learning for reinforcement learning."""

__version__ = "0.1.0"

# Bump when a code change changes results: it is part of every job id (see tscl/spec.py),
# so results produced by older code are never mixed with new ones.
# 2: evaluation episodes draw actions from their own streams (tscl/rl/evaluate.py).
ALGORITHM_VERSION = 2
