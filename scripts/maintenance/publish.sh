#!/usr/bin/env bash
# Publish the finished jobs of a running store in one step that stops at the first failure:
# their rows into results/published (publish_rows.py), docs/results.md and its figures
# regenerated from them (results_doc.py), then the published store's tests. Commit only after
# it exits 0 (a pipe through `tail` hides a failing test's exit status; this script does not).
#
#   scripts/maintenance/publish.sh results/thesis && git add -A docs results/published && git commit
set -euo pipefail
cd "$(dirname "$0")/../.."
RESULTS=${1:-results/thesis}
PYTHON=${PYTHON:-.venv/bin/python}
"$PYTHON" scripts/maintenance/publish_rows.py "$RESULTS" results/published
"$PYTHON" scripts/maintenance/results_doc.py
"$PYTHON" -m pytest -q -p no:randomly tests/test_published.py -m "slow or not slow"
