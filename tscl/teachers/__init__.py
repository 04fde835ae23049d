"""Teachers: who picks the student's next task (thesis "Teacher Curriculum Markov Decision
Process" and "Baselines")."""

from tscl.teachers.base import TEACHER_NAMES, Teacher, make_teacher

# Teacher observations (thesis "Teacher Observation") and rewards ("Reward Signal").
OBSERVATIONS = ("rh", "ptr", "lp", "alp", "ema", "fs-ema", "pca")

TEACHERS = TEACHER_NAMES

__all__ = ["OBSERVATIONS", "TEACHERS", "Teacher", "make_teacher"]
