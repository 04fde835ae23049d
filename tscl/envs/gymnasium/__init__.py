"""The `gymnasium` suite: any Gymnasium task set (tscl/envs/gymnasium/suite.py)."""
