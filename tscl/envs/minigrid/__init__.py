"""The `minigrid` suite: the thesis's 18 MiniGrid tasks (docs/evaluation.md, "The arrays backend")."""
