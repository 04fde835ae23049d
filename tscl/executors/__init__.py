"""Executors run a list of jobs: local worker processes (default) or a Ray cluster."""
