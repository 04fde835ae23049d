"""Teachers: who picks the student's next task (thesis "Teacher Curriculum Markov Decision
Process" and "Baselines")."""

from tscl.teachers.base import TEACHERS, Teacher, make_teacher

# Teacher observations (thesis "Teacher Observation") and rewards ("Reward Signal").
OBSERVATIONS = ("rh", "ptr", "lp", "alp", "ema", "fs-ema", "pca")
REWARDS = ("source", "target")
TRANSFERS = ("policy", "reward", "both")

__all__ = ["OBSERVATIONS", "REWARDS", "TEACHERS", "TRANSFERS", "Teacher", "make_teacher"]
