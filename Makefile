# The two commands of the README: `make demo` and `make test`. Both create .venv on first use.
# torch is pinned to the CPU build that this project's machines carry (a bare `torch` would pull
# a multi-GB CUDA build); override with `make TORCH=torch==X.Y.Z ...`.
PYTHON ?= python3
TORCH ?= torch==2.13.0
VENV := .venv
BIN := $(VENV)/bin
EXTRAS ?= dev,ray,football
# The demo needs MiniGrid only: no test tools, no Ray, no football engine (0.7 GB of EnvPool
# and its assets), so a first `make demo` downloads the least.
DEMO_EXTRAS ?=
# No bytecode at install time (uv's default too): Python writes it on first import, for the
# modules a run imports only, instead of 260 MB for every module of every package.
PIP_FLAGS ?= --no-compile

# The quick part's per-test limit in seconds: CI's check (CI=true), off elsewhere (0).
QUICK_LIMIT_S ?= $(if $(filter true 1 yes,$(CI)),5,0)

.PHONY: install demo test learning-test mutation seam-audit lint bench bench-eval parity learning-parity bench-football bench-football-cnn bench-gymnasium gfootball clean-results

$(VENV)/.installed-$(EXTRAS): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet $(PIP_FLAGS) "$(TORCH)"
	$(BIN)/python -m pip install --quiet $(PIP_FLAGS) -e ".$(if $(EXTRAS),[$(EXTRAS)])"
	touch $@

install: $(VENV)/.installed-$(EXTRAS)

# The thesis's best-results grid (tab:gridworldBestResults: every teacher, and each task alone)
# at smoke scale (real MiniGrid, real PPO, seconds per job), then its table as `tscl report`
# builds it.
demo:
	$(MAKE) --no-print-directory install EXTRAS="$(DEMO_EXTRAS)"
	$(BIN)/tscl run experiments.toml --scale smoke --only experiment=gridworld-best --only experiment=gridworld-none
	$(BIN)/tscl report --table gridworld-best --scale smoke
	@echo "smoke scale: 2 CMDP steps per job and 1 evaluation episode per task: the table shows that every teacher runs end to end through the store and the report, not which one is better. Its columns differ by the luck of single episodes (a task solved once reads 1.00, else 0.00); --scale mini shows learning. The jobs it names as missing are the heuristic teachers' reward and both transfer, among which the table would pick each teacher's best configuration, as the thesis's does."

# The quick part first, exactly as the README gives it (so it keeps collecting), then the slow
# part. A module with module fixtures runs in one worker (xdist_group), so each fixture is
# computed once. Every test over 5 s is listed; in CI (.ci/run sets CI=true) one in the quick
# part over 5 s that is not marked slow fails (tests/conftest.py): a check of the suite's
# shape on CI's machine, not a user's failure, since a busy laptop takes longer for every
# test (QUICK_LIMIT_S=0 turns it off, QUICK_LIMIT_S=5 on). The tests start hundreds of Python processes (runs,
# workers, shards, Ray): Python may cache the bytecode of what they import in .venv (the
# install writes none, PIP_FLAGS), whatever PYTHONDONTWRITEBYTECODE says; without the cache
# each start compiles torch's modules again (4.4 s against 2.2 s per start, measured).
test: install
	env -u PYTHONDONTWRITEBYTECODE TSCL_QUICK_TEST_LIMIT_S=$(QUICK_LIMIT_S) $(BIN)/pytest -m "not slow" -n 2 --dist loadgroup --durations=0 --durations-min=5
	env -u PYTHONDONTWRITEBYTECODE $(BIN)/pytest -m "slow and not learning" -n 2 --dist loadgroup --durations=0 --durations-min=5

# The learning checks of minutes that `make test` leaves out (DoorKey-5x5 to 0.8, about 2 min).
learning-test: install
	env -u PYTHONDONTWRITEBYTECODE $(BIN)/pytest -m learning --durations=0

# Mutation testing of the pure core against the fast tests (scripts/maintenance/mutation.py): the score per
# module and every surviving mutant. Not in CI (tens of minutes on 2 cores); resumes if stopped.
mutation: install
	$(BIN)/python scripts/maintenance/mutation.py

# The seam bugs of docs/testing.md planted one at a time in a scratch copy (scripts/maintenance/seam_audit.py).
seam-audit: install
	$(BIN)/python scripts/maintenance/seam_audit.py

lint: install
	$(BIN)/ruff check tscl tests scripts
	$(BIN)/ruff format --check tscl tests scripts

# Observation paths on all 18 tasks, tscl vs Stable-Baselines3 PPO, one thesis-scale CMDP step.
bench: install
	$(BIN)/python -m pip install --quiet -e ".[bench]"
	$(BIN)/python scripts/benchmarks/bench.py --all-tasks --sb3 --cmdp-step

# Evaluation and CMDP step before/after the evaluation engine, 1 and 2 cores (docs/evaluation.md).
bench-eval: install
	$(BIN)/python scripts/benchmarks/bench_eval.py

# The numpy minigrid backend against the reference for 1,000,000 random steps per task family.
parity: install
	$(BIN)/python scripts/studies/minigrid_parity.py --steps 1000000

# tscl's student beside Stable-Baselines3's PPO on 4 tasks x 8 seeds (docs/ppo.md); resumable.
learning-parity: install
	$(BIN)/python -m pip install --quiet -e ".[reference]"
	$(BIN)/python scripts/studies/learning_parity.py --jobs 2 --figure docs/figures/learning_parity.png

# Google's original football engine (the `gfootball` backend), built from source for .venv.
gfootball: install
	scripts/maintenance/install_gfootball.sh

# Football: engine steps/s per backend and thread count, student training, thesis-scale estimate.
bench-football: install
	$(BIN)/python scripts/benchmarks/bench_football.py --train --estimate

# The football CNN's evaluation chunk: profile, variants, bits compared (docs/cluster.md).
bench-football-cnn: install
	$(BIN)/python scripts/benchmarks/bench_football_cnn.py

# Gymnasium environments through the gymnasium suite against SyncVectorEnv (docs/suites.md).
bench-gymnasium: install
	$(BIN)/python scripts/benchmarks/bench_gymnasium.py
