#!/usr/bin/env bash
# The thesis-scale jobs of the published store (docs/results.md), in the order that gives the
# first full answer soonest: seed 1 of every job, then seeds 2 and 3. Each `tscl run` skips
# finished jobs and resumes unfinished ones from their last checkpoint, so this script can be
# started again at any time (the checkpoints stay in RESULTS, on this machine; on another
# machine an unfinished job starts again from step 0, and the finished ones are copied from
# results/published so that they are not run again).
#
#   nohup nice -n 19 scripts/maintenance/published_queue.sh results/thesis > results/queue.log 2>&1 &
#
# To keep editing this checkout while the queue runs for hours, run it from a worktree of a
# fixed commit, so that no job starts on half-edited code (RESULTS stays in the checkout):
#
#   git worktree add --detach ../queue-tree HEAD && cd ../queue-tree
#   PYTHONPATH=$PWD TSCL=$OLDPWD/.venv/bin/tscl nohup nice -n 19 \
#       scripts/maintenance/published_queue.sh $OLDPWD/results/thesis >> $OLDPWD/results/queue.log 2>&1 &
#
# Publish what finished with scripts/maintenance/publish.sh RESULTS (rows, the regenerated
# docs/results.md, the published store's tests). One job at a time: on a 2-core machine that is
# one per free core but one (a job evaluates on the cores it finds idle).
set -uo pipefail
cd "$(dirname "$0")/../.."
RESULTS=${1:-results/thesis}
TSCL=${TSCL:-.venv/bin/tscl}
run() { "$TSCL" run experiments.toml --scale thesis --results "$RESULTS" --jobs 1 --yes "$@"; }
NONE=(--only experiment=gridworld-none --only student.network=mlp)
LEARNED=(--only experiment=gridworld-learned-teacher)
SEPARATE=(--only experiment=gridworld-learned-teacher-separate)
CURRICULA=(--only experiment=gridworld-best --only experiment=teacher-zoo)
# the learned teacher's verdict needs uniform and the best heuristic (Thompson at seed 1) too
VERDICT=(--only experiment=gridworld-best --only teacher=uniform --only teacher=thompson)

# A fresh machine has no RESULTS: the published store's finished jobs (their rows) go there
# first, so that `tscl run` skips them (it reads a job's status from its job.parquet) instead of
# running them again for hours. A job already in RESULTS keeps its own folder.
PUBLISHED=${PUBLISHED:-results/published}
mkdir -p "$RESULTS/jobs"
for job in "$PUBLISHED"/jobs/*/; do
    [ -e "$RESULTS/jobs/$(basename "$job")" ] || cp -r "$job" "$RESULTS/jobs/"
done

# the None cells furthest from the thesis first (the student-fidelity issue's gaps)
run "${NONE[@]}" --only seed=1 --only task=DoorKey-6x6 --only task=FourRooms \
    --only task=MultiRoom-N2-S4 --only task=KeyCorridor-S3R1
# seed 1 of every job: the curricula first (the learned teacher's verdict needs them), then
# the single-task jobs
run "${LEARNED[@]}" --only seed=1
run "${CURRICULA[@]}" --only seed=1
run "${NONE[@]}" --only seed=1
# then the learned teacher's verdict at 2 and 3 seeds, and the variant with the value's own
# torso (docs/teachers.md, "A learned teacher that stopped learning"): the shared torso's seeds
# 2 and 3 both stayed uniform, so the variant's three seeds come before the baselines' third
run "${LEARNED[@]}" --only seed=2
run "${VERDICT[@]}" --only seed=2
run "${SEPARATE[@]}" --only seed=1
run "${LEARNED[@]}" --only seed=3
run "${SEPARATE[@]}" --only seed=2
run "${SEPARATE[@]}" --only seed=3
run "${VERDICT[@]}" --only seed=3
# then every other curriculum and the single-task jobs, seeds 2 and 3
for seed in 2 3; do
    run "${CURRICULA[@]}" --only seed=$seed
    run "${NONE[@]}" --only seed=$seed
done
