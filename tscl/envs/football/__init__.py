"""The `football` suite: Google Research Football on EnvPool or gfootball (docs/football.md)."""
