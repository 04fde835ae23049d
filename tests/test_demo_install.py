"""`make demo` installs tscl without its extras: no scipy (the `stats` extra) and no polars (the
`polars` extra). The commands of the README's first hour must work without them, and the one
that needs scipy (the power analysis) must say what to install. The two packages are hidden
from a CLI subprocess here (a None entry in sys.modules makes their import fail)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PUBLISHED = ROOT / "results" / "published"
HIDE_EXTRAS = (
    "import sys; sys.modules.update(scipy=None, polars=None); "
    "from tscl.cli import app; sys.argv[0] = 'tscl'; app()"
)


def tscl_without_extras(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", HIDE_EXTRAS, *args], cwd=ROOT, capture_output=True, text=True
    )


@pytest.mark.slow  # a whole thesis table over the published store: 3 s, 7 s on a loaded machine
def test_reports_need_no_scipy():
    table = tscl_without_extras("report", "--table", "gridworld-best", "--results", str(PUBLISHED))
    assert table.returncode == 0, table.stderr
    assert "| Empty-5x5 |" in table.stdout


def test_queries_need_no_polars():
    query = "SELECT job_id, teacher FROM jobs ORDER BY job_id LIMIT 2"
    csv = tscl_without_extras("query", query, "-r", str(PUBLISHED), "-f", "csv")
    assert csv.returncode == 0 and csv.stdout.splitlines()[0] == "job_id,teacher"
    rows = json.loads(
        tscl_without_extras("query", query, "-r", str(PUBLISHED), "-f", "json").stdout
    )
    assert [sorted(row) for row in rows] == [["job_id", "teacher"]] * 2


def test_the_plan_says_its_power_check_needs_the_stats_extra(tmp_path):
    # an experiment named like a thesis table: the plan checks its seeds' power
    grid = tmp_path / "experiments.toml"
    grid.write_text('[experiment.gridworld-best]\nteacher = "uniform"\nseed = [1, 2]\n')
    plan = tscl_without_extras("plan", str(grid), "--scale", "smoke")
    assert plan.returncode == 0, plan.stderr
    assert "the seeds' power check needs scipy: pip install 'tscl[stats]'" in plan.stderr


def test_the_power_analysis_names_the_extra_it_needs():
    from tscl.reports import power

    assert power.available()  # the test tools include the stats extra
    power_of = "from tscl.reports.power import power; power(0.5, 0.3, 3)"
    hidden = subprocess.run(
        [sys.executable, "-c", f"import sys; sys.modules['scipy'] = None; {power_of}"],
        capture_output=True,
        text=True,
    )
    assert "UsageError: the power analysis needs scipy: pip install 'tscl[stats]'" in hidden.stderr
