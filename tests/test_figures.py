"""Figures on a small SYNTHETIC store (made-up rows through the real store API, in a temporary
folder): each figure is produced, with the series and labels it should have."""

import numpy as np
import pytest
from helpers import write_curve_job

from tscl.experiments.parser import Document, expand
from tscl.reports.figures import FIGURES, make_figure, save

pytestmark = pytest.mark.xdist_group("figures")  # its module fixtures run once


GRID = """
[scale.syn]
teacher_steps = 3
student_steps = 100
[experiment.curricula]
teacher = "ppo"
observation = ["ptr", "ema"]
transfer = ["policy", "reward"]
seed = [1, 2]
[experiment.alpha]
teacher = "ppo"
observation = "ema"
alpha = [0.1, 0.5]
seed = [1, 2]
[experiment.none]
teacher = "none"
task = ["Empty-16x16", "FourRooms"]
student.network = ["mlp", "cnn"]
seed = [1]
"""


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("synthetic-store")
    jobs = expand(Document.parse(GRID), "syn")
    for n, job in enumerate(jobs):
        write_curve_job(root, job, 3, lambda step, n=n: 0.01 * (n + 1) * (step + 1),
                        lambda step: np.full(18, 1 / 18))  # fmt: skip
    return root, jobs


def test_transfer_curves_have_a_series_per_observation_that_ran(store):
    root, jobs = store
    fig, drawn = make_figure("transfer-learning-curves", jobs, root, "syn")
    assert drawn.series["Policy"] == ["PTR", "EMA"] and drawn.series["Reward"] == ["PTR", "EMA"]
    assert drawn.series["Both"] == []
    assert "Both: RH" in drawn.missing and "Policy: PCA" in drawn.missing
    ax = fig.axes[0]
    assert ax.get_xlabel() == "student steps" and ax.get_ylabel() == "total mean return"
    assert [line.get_label() for line in ax.get_lines()] == ["PTR", "EMA"]
    np.testing.assert_allclose(ax.get_lines()[0].get_xdata(), [100, 200, 300])


def synthetic_value(jobs, job, step):
    """The fixture's per-task return of `job` after `step`: 0.01 * (its index + 1) * (step + 1)."""
    return 0.01 * ([j.job_id for j in jobs].index(job.job_id) + 1) * (step + 1)


def test_alpha_curves_average_the_seeds(store):
    root, jobs = store
    fig, drawn = make_figure("alpha-learning-curves", jobs, root, "syn")
    assert drawn.series["EMA"] == ["0.1", "0.5"]
    seeds = [
        j
        for j in jobs
        if j.spec.observation == "ema" and dict(j.spec.teacher_params).get("alpha") == 0.1
    ]
    assert sorted(j.spec.seed for j in seeds) == [1, 2]
    # the total over the 18 tasks, per seed; the line is their mean, the band their min and max
    totals = np.array([[18 * synthetic_value(jobs, j, t) for t in range(3)] for j in seeds])
    line = fig.axes[0].get_lines()[0]
    np.testing.assert_allclose(line.get_ydata(), totals.mean(axis=0))
    band = fig.axes[0].collections[0].get_paths()[0].vertices[:, 1]
    np.testing.assert_allclose([band.min(), band.max()], [totals.min(), totals.max()])


@pytest.mark.slow
def test_every_figure_is_written_as_png_and_pdf(store, tmp_path):
    root, jobs = store
    for name in FIGURES:
        fig, _ = make_figure(name, jobs, root, "syn")
        paths = save(fig, tmp_path / name)
        assert [p.suffix for p in paths] == [".png", ".pdf"] and all(
            p.stat().st_size > 1000 for p in paths
        )
    fig, drawn = make_figure("cnn-vs-mlp", jobs, root, "syn")
    assert drawn.series["final return"] == ["MLP", "CNN"] and "MLP: Empty-5x5" in drawn.missing
    fig, drawn = make_figure("sample-efficiency", jobs, root, "syn")
    assert drawn.series["Empty-16x16"] == ["curriculum (PPO, PTR)", "none (task alone)"]
    assert drawn.series["DoorKey-16x16"] == ["curriculum (PPO, PTR)"]


@pytest.mark.slow
def test_all_writes_every_table_and_figure_and_an_index(store, tmp_path):
    from tscl.reports.catalog import FIGURE, TABLE, Request, reports_of
    from tscl.reports.index import write_all

    root, jobs = store
    index, _, _ = write_all(Request(jobs, root, "syn"), tmp_path / "all")
    text = index.read_text()
    assert set(reports_of(FIGURE)) == set(FIGURES)
    for name in FIGURES:
        assert f"![{name}]({name}.png)" in text and (tmp_path / "all" / f"{name}.pdf").exists()
    for name in reports_of(TABLE):  # the thesis's, sample-efficiency and the reference tables
        assert (tmp_path / "all" / f"{name}.md").exists()
    assert "cells complete (scale syn)" in text


def test_sample_efficiency_metrics_against_the_task_alone(store):
    from tscl.reports.efficiency import markdown, sample_efficiency

    root, jobs = store
    rows, missing = sample_efficiency(jobs, root, "syn", threshold=0.05)
    assert [(r.task, r.seed) for r in rows] == [("Empty-16x16", 1), ("FourRooms", 1)]
    assert any(m.startswith("DoorKey-16x16 seed 1") for m in missing)
    curriculum = next(
        j for j in jobs
        if j.spec.teacher == "ppo" and j.spec.observation == "ptr"
        and j.spec.transfer == "policy" and j.spec.seed == 1
    )  # fmt: skip
    for r in rows:
        alone = next(j for j in jobs if j.spec.teacher == "none" and j.spec.task == r.task
                     and j.spec.student.network == "mlp")  # fmt: skip
        # synthetic curves are c * (step + 1) at 100, 200, 300 steps; the metrics are the
        # curriculum's minus the task alone's: first point, last point, and the mean height
        # of the trapezoid area (c + 2c) / 2 + (2c + 3c) / 2 over 200 steps = 2c
        c = synthetic_value(jobs, curriculum, 0) - synthetic_value(jobs, alone, 0)
        assert c != 0
        assert r.jumpstart == pytest.approx(c)
        assert r.asymptotic == pytest.approx(3 * c)
        assert r.area == pytest.approx(2 * c)
    assert "| Empty-16x16 | 1 |" in markdown(rows, missing, "syn", 0.05)
