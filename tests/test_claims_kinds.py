"""Every kind of the thesis's claims (tscl/reports/claims.py) answered from a SYNTHETIC store:
made-up evaluation rows written through the real store API for the jobs of the repository's own
experiments.toml, so that each claim's tables are filled by the experiments the thesis's file
declares (a table filter that no longer finds its experiment's jobs leaves a claim "not
measured yet" and fails here).

Each test gives the jobs of a claim's tables returns built to give one verdict, then the
opposite one, and checks the verdict and the evidence texts (totals, per-task cells, spreads,
P(X > Y)) against values worked out by hand from those returns.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable
from pathlib import Path

import pytest
from test_reports import write_job

from tscl.envs.suite import get_suite
from tscl.experiments.parser import Document, expand
from tscl.experiments.spec import PlannedJob
from tscl.reports.build import build_table
from tscl.reports.claims import (
    CLAIMS,
    NONE_BEST,
    NOT_MEASURED,
    NOT_REPRODUCED,
    REPRODUCED,
    Evidence,
)
from tscl.reports.tables import TABLES

TASKS = get_suite("minigrid").tasks
EXPERIMENTS = Path(__file__).parents[1] / "experiments.toml"
SCALE = "syn"
UNRESOLVED = "cannot be told apart at 3 seeds"


@functools.cache
def thesis_jobs() -> tuple[PlannedJob, ...]:
    """The repository's experiments.toml at a two-step synthetic scale."""
    text = EXPERIMENTS.read_text() + f"\n[scale.{SCALE}]\nteacher_steps = 2\n"
    with warnings.catch_warnings():  # football's rounded budgets: not these tests' subject
        warnings.simplefilter("ignore")
        return tuple(expand(Document.parse(text), SCALE))


@pytest.fixture(scope="module", autouse=True)
def _expanded() -> None:
    """The file expanded once, in the module's setup rather than in its first test's time."""
    thesis_jobs()


@functools.cache
def needed(tables: tuple[str, ...]) -> frozenset[str]:
    """The ids of the jobs the cells of `tables` need (every one, read off an empty store)."""
    empty = Path("/nonexistent-synthetic-store")
    return frozenset(
        job_id
        for name in tables
        for job_id in build_table(TABLES[name], thesis_jobs(), empty, SCALE, "max").missing_jobs()
    )


Level = Callable[[PlannedJob, str], float]


def store(
    tmp_path: Path, tables: tuple[str, ...], level: Level, keep=lambda spec: True
) -> Evidence:
    """Write the jobs of `tables` (those whose spec `keep` takes): on each task `level(job,
    task)` + 0.01 x seed (so that runs differ by seed and the best run is seed 3's), and the
    evidence over the whole file."""
    ids = needed(tables)
    for job in thesis_jobs():
        if job.job_id in ids and keep(job.spec):
            write_job(tmp_path, job, value=lambda j, i: level(j, TASKS[i]) + 0.01 * j.spec.seed)
    return Evidence(thesis_jobs(), tmp_path, SCALE)


def alpha(job: PlannedJob) -> float:
    return dict(job.spec.teacher_params)["alpha"]


# ------------------------------------------------------------------ per task: the None column

NONE_HIGHER, NONE_LOWER = CLAIMS[1], CLAIMS[2]  # "None: higher on 8 of 19", "curricula: on hard"
BEST = ("gridworld-best",)


def none_level(losing: str = "") -> Level:
    """None 0.9 on the thesis's eight None-best tasks (but `losing`) and 0 elsewhere; every
    curriculum 0.5 everywhere."""
    eight = set(NONE_BEST) - {losing}
    return lambda job, task: (0.9 if task in eight else 0.0) if job.spec.teacher == "none" else 0.5


def test_per_task_claims_hold_when_each_task_is_separated_in_their_direction(tmp_path):
    evidence = store(tmp_path, BEST, none_level())
    better, worse = NONE_HIGHER.answer(evidence), NONE_LOWER.answer(evidence)
    assert better.verdict == REPRODUCED and worse.verdict == REPRODUCED
    # each task's best None seed (0.93) against the best curriculum's best run (seed 3: 0.53)
    assert "Empty-5x5: None 0.93, Uniform 0.53" in better.tscl
    assert "Empty-16x16: None 0.03, Uniform 0.53" in worse.tscl
    assert better.statistic.count("= 1.00 [1.00, 1.00]") == 8
    assert better.thesis.startswith("Empty-5x5: None 0.96, CMDP 0.93")  # tab:gridworldBestResults


def test_a_per_task_claim_fails_on_the_one_task_that_goes_the_other_way(tmp_path):
    answer = NONE_HIGHER.answer(store(tmp_path, BEST, none_level(losing="FourRooms")))
    assert answer.verdict == NOT_REPRODUCED + " (7 of 8 tasks hold)"
    assert "FourRooms: None 0.03, Uniform 0.53" in answer.tscl
    assert "FourRooms: P(None > Uniform) = 0.00 [0.00, 0.00]" in answer.statistic


# ------------------------------------------------------------------ pairwise: transfer methods

POLICY_ABOVE, THOMPSON_REWARD = CLAIMS[5], CLAIMS[7]
BASELINES = ("gridworld-transfer-baselines",)
TRANSFER_LEVEL = {"policy": 0.5, "reward": 0.3, "both": 0.1}


def test_policy_transfer_above_the_others_and_thompsons_exception_answer_together(tmp_path):
    evidence = store(tmp_path, BASELINES, lambda job, task: TRANSFER_LEVEL[job.spec.transfer])
    above, exception = POLICY_ABOVE.answer(evidence), THOMPSON_REWARD.answer(evidence)
    assert above.verdict == REPRODUCED
    # best runs' totals: 18 x 0.53, 18 x 0.33, 18 x 0.13
    assert "Uniform policy 9.54 vs reward 5.94" in above.tscl
    assert "Window policy 9.54 vs both 2.34" in above.tscl
    assert "P(Uniform policy > Uniform reward) = 1.00 [1.00, 1.00]" in above.statistic
    assert exception.verdict == NOT_REPRODUCED + " (0 of 1 pairs hold)"
    assert exception.tscl == "Thompson reward 5.94 vs policy 9.54"


def test_one_pair_the_other_way_fails_the_claim_and_gives_the_exception(tmp_path):
    def level(job, task):
        if job.spec.teacher == "thompson" and job.spec.transfer == "reward":
            return 0.7
        return TRANSFER_LEVEL[job.spec.transfer]

    evidence = store(tmp_path, BASELINES, level)
    assert POLICY_ABOVE.answer(evidence).verdict == NOT_REPRODUCED + " (7 of 8 pairs hold)"
    assert THOMPSON_REWARD.answer(evidence).verdict == REPRODUCED


def test_pairs_the_seeds_cannot_separate_leave_the_pairwise_claim_open(tmp_path):
    answer = POLICY_ABOVE.answer(store(tmp_path, BASELINES, lambda job, task: 0.5))
    assert answer.verdict == UNRESOLVED
    assert "P(LP policy > LP both) = 0.50 [0.39, 0.60]" in answer.statistic


# ------------------------------------------------------------------ best in a row, below all

BEST_OBSERVATIONS, RH_WORST, PCA_LIKE_UNIFORM = CLAIMS[8], CLAIMS[9], CLAIMS[10]
TRANSFER = ("gridworld-transfer",)


def policy(spec) -> bool:  # the Policy block's jobs: all that these claims compare
    return spec.transfer == "policy"


def observation_level(levels: dict[str, float], default: float = 0.1) -> Level:
    return lambda job, task: levels.get(job.spec.observation, default)


def test_the_best_observations_are_the_top_three_separated_from_the_rest(tmp_path):
    evidence = store(
        tmp_path, TRANSFER, observation_level({"ptr": 0.5, "ema": 0.5, "lp": 0.4}), policy
    )
    answer = BEST_OBSERVATIONS.answer(evidence)
    assert answer.verdict == REPRODUCED
    assert answer.tscl.startswith("RH 2.34, PTR 9.54, LP 7.74, ALP 2.34")
    # the weakest winner against the best of the rest
    assert answer.statistic == "P(LP > RH) = 1.00 [1.00, 1.00]"


def test_an_observation_outside_the_three_in_the_top_three_fails_the_claim(tmp_path):
    levels = {"ptr": 0.5, "ema": 0.5, "lp": 0.4, "alp": 0.6}
    answer = BEST_OBSERVATIONS.answer(store(tmp_path, TRANSFER, observation_level(levels), policy))
    assert answer.verdict == NOT_REPRODUCED
    assert answer.statistic == "P(LP > ALP) = 0.00 [0.00, 0.00]"


def test_rh_below_every_other_observation_and_above_one(tmp_path):
    below = RH_WORST.answer(
        store(tmp_path / "a", TRANSFER, observation_level({"rh": 0.1}, 0.5), policy)
    )
    assert below.verdict == REPRODUCED and below.statistic.startswith("P(RH > ")
    above_one = observation_level({"rh": 0.3, "alp": 0.2}, 0.5)
    answer = RH_WORST.answer(store(tmp_path / "b", TRANSFER, above_one, policy))
    assert answer.verdict == NOT_REPRODUCED
    assert answer.statistic == "P(RH > ALP) = 1.00 [1.00, 1.00]"


def test_pca_like_uniform_holds_where_the_seeds_cannot_tell_them_apart(tmp_path):
    tables = ("gridworld-transfer", "gridworld-transfer-baselines")

    def level(pca: float) -> Level:
        return lambda job, task: pca if job.spec.observation == "pca" else 0.3

    def compared(spec) -> bool:  # the two columns' jobs only: PCA's and Uniform's, policy transfer
        return spec.transfer == "policy" and (
            spec.observation == "pca" or spec.teacher == "uniform"
        )

    alike = PCA_LIKE_UNIFORM.answer(store(tmp_path / "a", tables, level(0.3), compared))
    assert alike.verdict == REPRODUCED
    assert alike.tscl == "PCA 5.94, Uniform 5.94"
    assert alike.statistic == "P(PCA > Uniform) = 0.50 [0.39, 0.60]"
    assert alike.thesis.startswith("PCA ") and ", Uniform " in alike.thesis
    apart = PCA_LIKE_UNIFORM.answer(store(tmp_path / "b", tables, level(0.6), compared))
    assert apart.verdict == NOT_REPRODUCED
    assert apart.tscl == "PCA 11.34, Uniform 5.94"  # 18 x 0.63, 18 x 0.33


# ------------------------------------------------------------------ spreads, source vs target

LOWER_SPREAD, SOURCE_ABOVE = CLAIMS[11], CLAIMS[12]
REWARD = ("gridworld-teacher-reward",)


def reward_level(target_step: float) -> Level:
    """Source 0.5 (+ 0.01 x seed); target 0.2 + `target_step` x seed: its spread over seeds is
    `target_step` / 0.01 times the source's."""
    return lambda job, task: (
        0.5 if job.spec.reward == "source" else 0.2 + (target_step - 0.01) * job.spec.seed
    )


def test_a_lower_spread_with_the_source_reward_and_source_above_target(tmp_path):
    evidence = store(tmp_path, REWARD, reward_level(target_step=0.1))
    spread, above = LOWER_SPREAD.answer(evidence), SOURCE_ABOVE.answer(evidence)
    assert spread.verdict == REPRODUCED
    assert spread.statistic == "standard deviations of the total"
    # totals 18 x (0.51, 0.52, 0.53): sd 0.18; target 18 x (0.3, 0.4, 0.5): sd 1.80
    assert spread.tscl.startswith("RH: 0.18 vs 1.80; PTR: 0.18 vs 1.80")
    assert above.verdict == REPRODUCED
    assert "PTR source 9.54 vs target 9.00" in above.tscl


def test_a_higher_spread_with_the_source_reward_is_not_reproduced(tmp_path):
    level = lambda job, task: 0.5 + (0.1 if job.spec.reward == "source" else 0.0) * job.spec.seed  # noqa: E731
    answer = LOWER_SPREAD.answer(store(tmp_path, REWARD, level))
    assert answer.verdict == NOT_REPRODUCED + " (0 of 6)"
    assert answer.tscl.startswith("RH: 1.98 vs 0.18")  # 18 x 0.11 a seed, 18 x 0.01


# ------------------------------------------------------------------ alpha, MLP against LSTM

ALPHA_HALF, MLP_ABOVE_LSTM = CLAIMS[13], CLAIMS[14]


def test_alpha_one_half_above_the_other_alphas(tmp_path):
    def level(best: float) -> Level:
        return lambda job, task: 0.5 if alpha(job) == best else 0.2

    answer = ALPHA_HALF.answer(store(tmp_path / "a", ("gridworld-alpha",), level(0.5)))
    assert answer.verdict == REPRODUCED
    assert answer.tscl == "0.5 9.54, 0.1 4.14, 0.3 4.14, 0.7 4.14, 0.9 4.14"
    other = ALPHA_HALF.answer(store(tmp_path / "b", ("gridworld-alpha",), level(0.9)))
    assert other.verdict == NOT_REPRODUCED and other.statistic.startswith("P(0.5 > 0.9) = 0.00")


def test_mlp_above_lstm_for_each_of_the_thesis_observations(tmp_path):
    def level(lstm_wins_on: str = "") -> Level:
        def value(job, task):
            lstm = job.spec.teacher_ppo.network == "lstm"
            wins = job.spec.observation == lstm_wins_on
            return 0.5 if lstm == wins else 0.2

        return value

    tables = ("teacher-mlp-vs-lstm",)
    held = MLP_ABOVE_LSTM.answer(store(tmp_path / "a", tables, level()))
    assert held.verdict == REPRODUCED
    assert (
        held.tscl
        == "PTR mlp 9.54 vs lstm 4.14; ALP mlp 9.54 vs lstm 4.14; FS-EMA mlp 9.54 vs lstm 4.14"
    )
    failed = MLP_ABOVE_LSTM.answer(store(tmp_path / "b", tables, level("alp")))
    assert failed.verdict == NOT_REPRODUCED + " (2 of 3 pairs hold)"


# ------------------------------------------------------------------ the second measure


def test_the_solved_fraction_follows_the_total_without_changing_its_verdict(tmp_path):
    def level(job, task):  # CMDP solves every task, the baselines the Empty ones only
        if job.spec.teacher == "ppo":
            return 0.5
        return 0.2 if task.startswith("Empty") else -0.05

    answer = CLAIMS[0].answer(store(tmp_path, BEST, level))
    assert answer.verdict == REPRODUCED
    # a solved task is a mean return > 0: 4 Empty tasks of 18 (seed 3's -0.05 + 0.03 < 0)
    assert answer.tscl.endswith(
        "; solved: CMDP 100%, Uniform 22%, LP 22%, Thompson 22%, Window 22%"
    )
    assert "; solved: CMDP " in answer.thesis


# ------------------------------------------------------------------ the thesis's side, whole

# Each claim's evidence from the thesis: its transcribed numbers (tscl/reports/thesis_numbers.json,
# checked against the LaTeX tables by tests/test_thesis_numbers.py), quoted whole.
THESIS_SIDE = {
    0: "CMDP 4.44, Uniform 1.75, LP 2.71, Thompson 2.83, Window 2.27; solved: CMDP 55%, "
       "Uniform 44%, LP 39%, Thompson 50%, Window 33%",
    5: "Uniform policy 1.75 vs reward 0.80; Uniform policy 1.75 vs both 0.47; LP policy 2.71 vs "
       "reward 0.51; LP policy 2.71 vs both 0.00; Thompson policy 1.94 vs reward 2.83; Thompson "
       "policy 1.94 vs both 0.00; Window policy 2.28 vs reward 0.45; Window policy 2.28 vs both "
       "0.52",
    8: "RH 2.34, PTR 4.44, LP 4.17, ALP 3.35, EMA 4.35, FS-EMA 3.72, PCA 1.64",
    10: "PCA 1.64, Uniform 1.75",
    11: "RH: 0.24 vs 0.49; PTR: 0.33 vs 0.36; LP: 0.33 vs 0.62; ALP: 0.33 vs 0.66; EMA: 0.42 vs "
        "0.51; FS-EMA: 0.22 vs 0.42",
    13: "0.5 4.35, 0.1 3.49, 0.3 3.01, 0.7 3.89, 0.9 4.23",
    14: "PTR mlp 4.44 vs lstm 2.97; ALP mlp 3.35 vs lstm 2.95; FS-EMA mlp 3.72 vs lstm 2.76",
}  # fmt: skip


@pytest.mark.parametrize("index", sorted(THESIS_SIDE))
def test_each_claim_quotes_the_thesiss_numbers_whole(tmp_path, index):
    answer = CLAIMS[index].answer(Evidence(thesis_jobs(), tmp_path, SCALE))  # an empty store
    assert answer.thesis == THESIS_SIDE[index]


def test_the_none_columns_claim_quotes_each_tasks_best_rival_in_the_thesis(tmp_path):
    answer = NONE_HIGHER.answer(Evidence(thesis_jobs(), tmp_path, SCALE))
    assert answer.thesis.split("; ")[3:5] == ["FourRooms: None 0.17, LP 0.09",
                                             "DoorKey-5x5: None 0.96, Uniform 0.17"]  # fmt: skip
    assert len(answer.thesis.split("; ")) == 8


# ------------------------------------------------------------------ a store with a job to go

# (claim, its tables, what the one job left out is: a test of its spec)
PARTIAL = [
    (NONE_HIGHER, BEST, lambda s: s.teacher == "none" and s.task == "FourRooms" and s.seed == 2),
    (POLICY_ABOVE, BASELINES, lambda s: (s.teacher, s.transfer, s.seed) == ("lp", "both", 3)),
    (BEST_OBSERVATIONS, TRANSFER,
     lambda s: (s.observation, s.transfer, s.seed) == ("alp", "policy", 1)),
    (PCA_LIKE_UNIFORM, ("gridworld-transfer", "gridworld-transfer-baselines"),
     lambda s: (s.observation, s.teacher, s.transfer, s.seed) == ("pca", "ppo", "policy", 2)),
    (LOWER_SPREAD, REWARD, lambda s: (s.observation, s.reward, s.seed) == ("lp", "target", 1)),
    (MLP_ABOVE_LSTM, ("teacher-mlp-vs-lstm",),
     lambda s: (s.observation, s.teacher_ppo.network, s.seed) == ("alp", "lstm", 3)),
]  # fmt: skip


@pytest.mark.parametrize("claim,tables,left_out", PARTIAL, ids=lambda p: getattr(p, "section", ""))
def test_a_claim_with_one_job_to_go_is_not_measured_yet_and_names_it(
    tmp_path, claim, tables, left_out
):
    out = [j.job_id for j in thesis_jobs() if j.job_id in needed(tables) and left_out(j.spec)]
    assert len(out) == 1
    ids = needed(tables) - set(out)
    for job in thesis_jobs():
        if job.job_id in ids:
            write_job(tmp_path, job, value=lambda j, i: 0.5 + 0.01 * j.spec.seed)
    answer = claim.answer(Evidence(thesis_jobs(), tmp_path, SCALE))
    assert answer.verdict == NOT_MEASURED and answer.missing == tuple(out), answer
    assert answer.thesis and answer.tscl  # both sides say what they have


def test_a_per_task_loss_is_final_with_a_baseline_configuration_still_to_run(tmp_path):
    """A measured None task that loses cannot be won back by a curriculum's other runs."""
    left_out = {(j.job_id) for j in thesis_jobs()
                if (j.spec.teacher, j.spec.transfer, j.spec.seed) == ("lp", "reward", 2)}  # fmt: skip
    level = none_level(losing="FourRooms")
    for job in thesis_jobs():
        if job.job_id in needed(BEST) - left_out:
            write_job(tmp_path, job, value=lambda j, i: level(j, TASKS[i]) + 0.01 * j.spec.seed)
    answer = NONE_HIGHER.answer(Evidence(thesis_jobs(), tmp_path, SCALE))
    assert answer.verdict == NOT_REPRODUCED + " (7 of 8 tasks hold)"
    assert answer.missing == tuple(left_out)


def test_per_task_texts_are_whole_and_undecided_tasks_leave_it_open(tmp_path):
    """A task where None and the curricula tie: no verdict at 3 seeds; each side's text whole."""

    def level(job, task):
        if job.spec.teacher != "none":
            return 0.5
        return 0.5 if task == "FourRooms" else (0.9 if task in NONE_BEST else 0.0)

    answer = NONE_HIGHER.answer(store(tmp_path, BEST, level))
    assert answer.verdict == UNRESOLVED
    expected = [
        f"{t}: None {0.53 if t == 'FourRooms' else 0.93:.2f}, Uniform 0.53" for t in NONE_BEST
    ]
    assert answer.tscl == "; ".join(expected)
    assert answer.statistic.split("; ")[3] == "FourRooms: P(None > Uniform) = 0.50 [0.06, 0.94]"
