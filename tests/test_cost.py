"""The cost model (tscl/planning/cost.py): its formula, by hand, on made-up per-step costs."""

from __future__ import annotations

import pytest

from tscl.envs.suite import get_suite
from tscl.experiments.spec import JobSpec
from tscl.planning import cost
from tscl.rl.config import StudentConfig

MADE_UP = {"costs": {"minigrid/mlp": {"train_s_per_step": 1e-4, "eval_s_per_step": 1e-5,
                                      "job_overhead_s": 7.0}}}  # fmt: skip


@pytest.fixture
def made_up_costs(monkeypatch):
    monkeypatch.setattr(cost, "cost_model", lambda: MADE_UP)


def test_evaluations_count_the_evaluated_steps_the_last_one_and_the_final_seeds():
    assert cost.evaluations(JobSpec(teacher_steps=1000, eval_every=1, final_eval_seeds=5)) == 1005
    assert cost.evaluations(JobSpec(teacher_steps=1000, eval_every=100, final_eval_seeds=5)) == 15
    # steps 100, ..., 1000 and the last one, 1001
    assert cost.evaluations(JobSpec(teacher_steps=1001, eval_every=100, final_eval_seeds=0)) == 11


def test_a_job_costs_overhead_plus_whole_rollouts_plus_evaluations_at_their_limits(made_up_costs):
    spec = JobSpec(teacher_steps=10, student_steps=10_000, eval_episodes=3, eval_every=5,
                   final_eval_seeds=1)  # fmt: skip
    limits = sum(get_suite("minigrid").max_steps(t) for t in get_suite("minigrid").tasks)
    # 10,000 steps are one rollout of 40 x 256 = 10,240; evaluated after steps 5 and 10, + final
    expected = 7.0 + 10 * 10_240 * 1e-4 + 3 * 3 * limits * 1e-5
    assert cost.job_core_seconds(spec) == pytest.approx(expected)
    # half the steps done: half the training and evaluations left, and a resume starts up again
    assert cost.job_core_seconds(spec, 5) == pytest.approx((expected - 7.0) / 2 + 7.0)
    assert cost.job_core_seconds(spec, 10) == 0.0


def test_an_unmeasured_network_has_unknown_cost_and_is_counted_apart(made_up_costs):
    known = JobSpec(teacher_steps=1)
    unknown = JobSpec(teacher_steps=1, student=StudentConfig(network="cnn"))
    total = cost.estimate([(known, 0), (unknown, 0)])
    assert (total.jobs, total.unknown) == (2, 1)
    assert total.core_hours == pytest.approx(cost.job_core_seconds(known) / 3600)
    # priced roughly as its training alone at MiniGrid's MLP cost (MiniGrid has no cnn here)
    assert total.rough_core_hours == pytest.approx(10_240 * 1e-4 / 3600)
    assert "(+ 1 job of unknown cost: under 0.01 core-hours of training" in total.describe()


def test_hours_of_jobs_of_unknown_cost_need_confirmation_too(made_up_costs):
    """Twenty thesis-budget jobs of a suite with no model: 20 x 1,000 x 10,240 steps at the
    made-up 1e-4 s train for 5.7 core-hours, though their modelled cost is zero."""
    unknown = JobSpec(teacher_steps=1000, student=StudentConfig(network="cnn"))
    many = cost.estimate([(unknown, 0)] * 20)
    assert many.core_hours == 0 and many.rough_core_hours == pytest.approx(20 * 1024 / 3600)
    assert many.needs_confirmation
    assert not cost.estimate([(unknown, 0)]).needs_confirmation  # 0.28 core-hours


def test_the_shipped_model_covers_the_thesis_suites_and_networks():
    for name in ("minigrid/mlp", "minigrid/cnn", "football/gfootball-cnn"):
        measured = cost.cost_model()["costs"][name]
        assert all(measured[key] > 0 for key in ("train_s_per_step", "eval_s_per_step"))


def test_the_run_summary_says_when_the_cost_model_is_off_by_more_than_30_percent():
    """SYNTHETIC wall times around the model's own estimate of a real spec."""
    from tscl.experiments.spec import JobSpec
    from tscl.planning.cost import calibration, job_core_seconds

    spec = JobSpec(teacher="uniform", teacher_steps=1000)
    estimate = job_core_seconds(spec)
    assert estimate > 600
    assert calibration([(spec, 1.2 * estimate, 1.0)]) is None  # within 30%
    assert calibration([(spec, 0.75 * estimate, 1.0)]) is None
    line = calibration([(spec, estimate, 1.0), (spec, 3 * estimate, 1.0)])
    assert line is not None and "the 2 finished jobs took" in line and "(2.00x)" in line
    # a job that asked for 2 cpus used up to twice its wall time in core-seconds
    assert "(2.00x)" in calibration([(spec, estimate, 2.0)])
    assert calibration([]) is None
    small = JobSpec(teacher="uniform", teacher_steps=2)  # seconds: start-up decides, no line
    assert calibration([(small, 10 * job_core_seconds(small), 1.0)]) is None


def test_a_run_is_priced_its_start_up_once(monkeypatch):
    monkeypatch.setattr(cost, "cost_model", lambda: {**MADE_UP, "run_start_s": 9.0})
    spec = JobSpec(teacher_steps=4)
    one, three = cost.estimate([(spec, 0)]), cost.estimate([(spec, 0)] * 3)
    assert one.core_hours * 3600 == pytest.approx(9.0 + cost.job_core_seconds(spec))
    assert three.core_hours * 3600 == pytest.approx(9.0 + 3 * cost.job_core_seconds(spec))
    assert cost.estimate([]).core_hours == 0.0  # nothing to run: no start-up either


def test_the_shipped_model_prices_a_runs_start_up():
    assert cost.run_start_seconds() > 0


def test_the_next_estimate_follows_this_machines_finished_jobs(made_up_costs, tmp_path):
    """A run records its finished jobs' measured and estimated core-seconds beside the results
    (tscl/planning/calibration.py); the next estimate on the same kind of machine is scaled by their
    ratio, per suite and network, and says so; another kind of machine, a damaged file or too
    small an estimate to judge by leave the model as measured."""
    from tscl.planning import calibration

    spec = JobSpec(teacher_steps=10, student_steps=10_000)
    plain = cost.estimate([(spec, 0)])
    # two finished jobs that took twice and four times their estimates of 500 s each, beside a
    # 3-second one (a smoke job: start-up and noise, left out)
    calibration.record(tmp_path, [("a" * 16, "minigrid/mlp", 1000.0, 500.0),
                                  ("b" * 16, "minigrid/mlp", 2000.0, 500.0),
                                  ("s" * 16, "minigrid/mlp", 1.0, 3.0)])  # fmt: skip
    found = calibration.load(tmp_path)
    assert found.ratios == {"minigrid/mlp": (3.0, 2)}
    scaled = cost.estimate([(spec, 0)], found)
    assert scaled.core_hours == pytest.approx(3 * plain.core_hours)
    assert scaled.describe().endswith(
        f"(calibrated to this machine's finished jobs: minigrid/mlp x3.00 (2 jobs), from "
        f"{tmp_path / 'calibration.json'})"
    )
    # the same job recorded again (a second run saw it done) counts once
    calibration.record(tmp_path, [("a" * 16, "minigrid/mlp", 1000.0, 500.0)])
    assert calibration.load(tmp_path).ratios == {"minigrid/mlp": (3.0, 2)}
    # a network without entries keeps the model's price
    cnn = JobSpec(teacher_steps=10, student=StudentConfig(network="cnn"))
    assert cost.calibrated_core_seconds(cnn, 0, found) == cost.job_core_seconds(cnn)
    # another kind of machine: none of this one's entries
    monkeypatch = pytest.MonkeyPatch()
    monkeypatch.setattr(calibration, "machine_kind", lambda: "aarch64, another CPU, 64 CPUs")
    assert calibration.load(tmp_path).ratios == {}
    monkeypatch.undo()
    # under ten minutes of estimates in all, or many jobs of a few seconds: not applied
    small = tmp_path / "small"
    small.mkdir()
    calibration.record(small, [("c" * 16, "minigrid/mlp", 400.0, 200.0)]
                       + [(f"{k:016d}", "minigrid/mlp", 1.0, 3.0) for k in range(300)])  # fmt: skip
    assert (small / "calibration.json").exists() and calibration.load(small).ratios == {}
    (tmp_path / "calibration.json").write_text("{not json")
    assert calibration.load(tmp_path).ratios == {}
