#!/usr/bin/env bash
# The thesis-scale jobs of the published store (docs/results.md), in the order that gives the
# first full answer soonest (below: this round's order). Each `tscl run` skips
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

# The third round (docs/results.md, "The thesis like for like"), in the order that answers the
# thesis's tables soonest; the 87 jobs of the first two rounds are skipped (copied above).
BASELINES=(--only experiment=gridworld-baselines)
# a. tab:gridworldTransferBaseline: the heuristic teachers' reward and both transfer (their
#    policy-transfer jobs are gridworld-best's, already published), one seed of each at a time
for seed in 1 2 3; do
    run "${BASELINES[@]}" --only seed=$seed
done
# b. the CMDP teacher with policy transfer and source reward over the observations not yet run:
#    the Policy row of tab:gridworldTransferMethod and the source half of the teacher reward
POLICY_OBS=(--only experiment=gridworld-transfer --only transfer=policy)
for seed in 1 2 3; do
    run "${POLICY_OBS[@]}" --only seed=$seed
done
# c. the target reward (tab:gridworldTeacherReward), then reward and both transfer for the CMDP
#    teacher (the rest of tab:gridworldTransferMethod)
for seed in 1 2 3; do
    run --only experiment=gridworld-teacher-reward --only reward=target --only seed=$seed
done
for seed in 1 2 3; do
    run --only experiment=gridworld-transfer --only seed=$seed
done
