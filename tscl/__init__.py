"""tscl: teacher-student curriculum learning for reinforcement learning."""

__version__ = "0.1.0"

# Bump when a code change changes results: it is part of every job id (see tscl/spec.py),
# so results produced by older code are never mixed with new ones.
# 2: each evaluation episode draws its actions from its own stream, and the logits come from
#    a row-independent forward pass (fixed chunks of 64 rows, an exact fixed-point first layer
#    for the MLP): docs/evaluation.md.
# 3: the value loss is c1 x mean squared error, as the thesis writes it (section "Proximal
#    Policy Optimization"), not c1 x half of it (OpenAI baselines' convention): docs/ppo.md.
ALGORITHM_VERSION = 3
