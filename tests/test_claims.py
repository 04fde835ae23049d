"""The thesis's claims answered from a SYNTHETIC store (made-up evaluation rows written through
the real store API into a temporary folder, as tests/test_reports.py does): each verdict of
tscl/reports/claims.py from rows built to give it."""

import pytest
from test_reports import write_job

from tscl.experiments.parser import Document, expand
from tscl.reports.claims import CLAIMS, NOT_MEASURED, NOT_REPRODUCED, REPRODUCED, Evidence

GRID = """
[scale.syn]
teacher_steps = 2
[experiment.baselines]
teacher = ["uniform", "lp", "thompson", "window"]
transfer = ["policy", "reward", "both"]
seed = [1, 2, 3]
[experiment.cmdp]
teacher = "ppo"
observation = "ptr"
seed = [1, 2, 3]
"""
BEATS_BASELINES = CLAIMS[0]  # "the CMDP agent outperforms the baselines"
LP_STRONGEST = CLAIMS[3]  # "... learning progress estimate yields the strongest baseline"


def returns(cmdp: float, baselines: float):
    """Every task: `cmdp` for the PPO teacher, `baselines` for the others, plus 0.01 x seed
    (so that runs differ and the bootstrap has something to resample)."""

    def value(job, task_index: int) -> float:
        level = cmdp if job.spec.teacher == "ppo" else baselines
        return level + 0.01 * job.spec.seed

    return value


def store(tmp_path, value, leave_out=()):
    jobs = expand(Document.parse(GRID), "syn")
    for job in jobs:
        if (job.spec.teacher, job.spec.transfer, job.spec.seed) not in leave_out:
            write_job(tmp_path, job, value=value)
    return Evidence(jobs, tmp_path, "syn")


def test_a_claim_the_seeds_separate_in_its_direction_is_reproduced(tmp_path):
    answer = BEATS_BASELINES.answer(store(tmp_path, returns(cmdp=0.5, baselines=0.1)))
    assert answer.verdict == REPRODUCED and not answer.missing
    assert answer.statistic.startswith("P(CMDP > ") and "= 1.00 [1.00, 1.00]" in answer.statistic
    # the best run (seed 3): 18 tasks x 0.53, and the baselines' 18 x 0.13
    assert "CMDP 9.54, Uniform 2.34" in answer.tscl and "solved: CMDP 100%" in answer.tscl


def test_a_win_with_a_baseline_configuration_still_to_run_is_not_measured_yet(tmp_path):
    evidence = store(tmp_path, returns(0.5, 0.1), leave_out=[("lp", "reward", 2)])
    answer = BEATS_BASELINES.answer(evidence)
    assert answer.verdict == NOT_MEASURED and len(answer.missing) == 1


def test_a_loss_to_a_measured_baseline_is_final_whatever_is_still_to_run(tmp_path):
    """The jobs still to run add baseline runs only: a best configuration can only get better."""
    evidence = store(tmp_path, returns(0.1, 0.5), leave_out=[("lp", "reward", 2)])
    answer = BEATS_BASELINES.answer(evidence)
    assert answer.verdict == NOT_REPRODUCED and len(answer.missing) == 1


def test_columns_the_seeds_cannot_separate_cannot_be_told_apart(tmp_path):
    """Every baseline the same: LP is not above the others by any margin the runs show."""
    answer = LP_STRONGEST.answer(store(tmp_path, returns(0.5, 0.1)))
    assert answer.verdict == "cannot be told apart at 3 seeds", answer
    assert "P(LP > " in answer.statistic and "0.50" in answer.statistic


@pytest.mark.parametrize("claim", CLAIMS, ids=lambda c: c.sentence[:40])
def test_every_claim_answers_an_empty_store_with_not_measured_yet(tmp_path, claim):
    jobs = expand(Document.parse(GRID), "syn")
    answer = claim.answer(Evidence(jobs, tmp_path, "syn"))
    assert answer.verdict == NOT_MEASURED and answer.thesis
