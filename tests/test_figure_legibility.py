"""Every kind of figure tscl draws shows every series it draws: a legend entry per series that
looks like it, no two series alike, no legend over the data, no series hidden under another
(tests/figure_checks.py checks the drawn artists). The curve, bar and sampling figures are
drawn from a SYNTHETIC store made to be hard (series that coincide, curves through the corners
where legends used to sit); the page's own figures from the published store's real rows."""

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from figure_checks import problems, series_count
from helpers import load_script, write_curve_job

from tscl.experiments.parser import Document, expand
from tscl.reports.figures import FIGURES, make_figure

pytestmark = pytest.mark.xdist_group("figure-legibility")  # its module fixtures run once

ROOT = Path(__file__).resolve().parent.parent
PUBLISHED = ROOT / "results" / "published"

GRID = """
[scale.syn]
teacher_steps = 4
student_steps = 10240  # whole rollouts: no rounding warning
[experiment.curricula]
teacher = "ppo"
observation = ["ptr", "ema", "rh", "pca"]
transfer = ["policy", "reward"]
seed = [1, 2]
[experiment.heuristics]
teacher = ["uniform", "lp", "thompson"]
transfer = "policy"
seed = [1, 2]
[experiment.none]
teacher = "none"
task = ["Empty-16x16", "DoorKey-16x16", "FourRooms"]
student.network = ["mlp", "cnn"]
seed = [1, 2]
"""


def _value(index: int, step: int) -> float:
    """Per-task return of job `index` after `step`: half the jobs rise and half fall through
    the same points, so that series coincide and cross the panels' corners."""
    rising = 0.05 * (step + 1)
    return rising if index % 2 == 0 else 0.05 * (4 - step)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("synthetic-legibility-store")
    jobs = expand(Document.parse(GRID), "syn")
    for n, job in enumerate(jobs):
        write_curve_job(root, job, 4, lambda step, n=n: _value(n, step),
                        lambda step: np.roll(np.linspace(1, 2, 18), step) / 27)  # fmt: skip
    return root, jobs


def _checked(fig, least: int) -> None:
    try:
        assert series_count(fig) >= least, "the figure drew fewer series than its data has"
        assert problems(fig) == []
    finally:
        plt.close(fig)


@pytest.mark.parametrize(
    "name",
    [name for name in FIGURES if name != "value-shaping"],  # a map, no series
)
def test_every_figure_of_report_figure_shows_every_series(store, name):
    root, jobs = store
    fig, drawn = make_figure(name, jobs, root, "syn")
    assert not drawn.empty
    _checked(fig, max(len(series) for series in drawn.series.values()))


@pytest.mark.parametrize("figure", ["learning-curves", "teacher-sampling"])
def test_an_experiments_figures_show_every_series(store, figure):
    from tscl.reports.experiment import experiment_figure

    root, jobs = store
    fig, drawn = experiment_figure(figure, jobs, "curricula", root, "syn")
    _checked(fig, max(len(series) for series in drawn.series.values()))


def test_the_power_figure_keeps_its_legend_off_a_curve_crossing_the_target():
    from tscl.reports.power import PowerCurve, power_figure

    # eleven pairs, from one answered at 3 seeds to one never answered, all through 80%
    curves = [PowerCurve(f"pair {k}", 0.05 + 0.1 * k, 0.3) for k in range(11)]
    _checked(power_figure(curves, "power"), 11)


def test_the_learning_parity_figure_has_an_entry_for_every_learner_of_every_panel():
    import importlib.util

    path = ROOT / "scripts" / "studies" / "learning_parity.py"
    spec = importlib.util.spec_from_file_location("learning_parity", path)
    parity = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(parity)
    steps = list(range(0, 5000, 500))
    runs = {
        (name, task): [{"curve": [(s, min(1.0, s / 5000 * (k + 1) / 4)) for s in steps]}] * seeds
        for k, name in enumerate(parity.LEARNERS)
        for task, seeds in (("DoorKey-5x5", 8), ("Empty-5x5", 4))
        if task == "DoorKey-5x5" or k < 2  # DoorKey has all four learners, Empty two
    }
    _checked(parity.draw(runs, ["Empty-5x5", "DoorKey-5x5"]), 4)


@pytest.mark.parametrize("figure", ["profiles_figure", "power_plot_figure", "none_figure"])
def test_the_published_pages_figures_show_every_series(figure):
    """docs/figures/zoo_profiles.png (11 teachers), zoo_power.png and none_far_from_thesis.png,
    drawn from the published store as scripts/maintenance/results_doc.py draws them."""
    results_doc = load_script("results_doc")
    fig = getattr(results_doc, figure)(PUBLISHED)
    if fig is None:
        pytest.skip("no single-task student is far from the thesis: the page has no such figure")
    _checked(fig, 2)


def test_the_checks_find_what_a_default_matplotlib_figure_hides():
    """The checks can fail: 11 series on the default 10-colour cycle with the legend over the
    data, a seed under a solid reference line drawn after it, a series with no entry."""
    fig, (crowded, hidden) = plt.subplots(1, 2)
    for k in range(11):
        crowded.plot([0, 1], [k, k + 1], label=f"teacher {k}")
    crowded.legend(loc="center")
    hidden.plot([0, 1], [0.5, 0.5], label="seed 2")
    hidden.axhline(0.5, color="0.3", linewidth=2, label="thesis")
    hidden.plot([0, 1], [0, 1], label="seed 3")
    hidden.legend(hidden.lines[:2], ["seed 2", "thesis"], loc="lower right")
    found = problems(fig)
    plt.close(fig)
    assert (
        "series 'teacher 10' and 'teacher 0' look alike: ('line', '#1f77b4', '-', 'None')" in found
    )
    assert any(p.startswith("a legend covers 'teacher") for p in found)
    assert "'seed 2' is hidden under 'thesis'" in found
    assert "series 'seed 3' has no legend entry" in found
