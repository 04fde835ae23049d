"""The names of the report statistics (`tscl report --stat`), in one place and without the
statistics themselves (numpy and the bootstrap), so that the CLI can list them cheaply;
tscl/reports/statistics.py registers one function under each."""

# over the seeds of a report cell
PER_SEED = ("max", "mean", "iqm")
# over a column's runs x tasks scores
PER_RUN = ("iqm-runs", "mean-runs", "median-runs", "optimality-gap")
