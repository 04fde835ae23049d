"""`tscl report`'s modes (tscl/cli/report_command.py): each takes only its own options, and an
option given to a mode that does not read it is refused (exit 2) before anything is read or
written, instead of being ignored."""

import inspect
from dataclasses import fields

import pytest
from typer.testing import CliRunner

from tscl.cli import app
from tscl.cli.report_command import _STORE_OPTIONS, MODES, ReportOptions, report

# (the arguments, an option the mode does not take, what the refusal says the mode takes)
REFUSED = [
    (["--table", "gridworld-best", "--only", "seed=1"], "--only chooses the jobs of a figure"),
    (["--table", "gridworld-best", "--figure", "teacher-sampling"],
     "--figure takes --out FILE, --only and --strict; not --table"),
    (["--figure", "teacher-sampling", "--out", "f", "--stat", "iqm"],
     "--figure takes --out FILE, --only and --strict; not --stat"),
    (["--all", "--out", "d", "--format", "latex"], "--all takes --out DIR, --stat, --strict and --threshold; not --format"),
    (["--power", "--table", "gridworld-best", "--compare", "thesis"], "; not --compare"),
    (["--profile", "--table", "gridworld-best", "--out", "p", "--explain"], "; not --explain"),
    (["--experiment", "mine", "--table", "gridworld-best"], "--experiment builds its own table"),
    (["--experiment", "mine", "--threshold", "0.3"], "; not --threshold"),
    (["--html", "page", "--experiment", "mine", "--figure", "learning-curves"],
     "--html DIR takes --experiment NAME or --table NAME"),
    (["--html", "page", "--experiment", "mine", "--out", "x"], "; not --out"),
    (["--compare-columns", "A,B", "--table", "gridworld-best", "--strict"], "; not --strict"),
]  # fmt: skip


@pytest.mark.parametrize("arguments,said", REFUSED, ids=lambda a: " ".join(a)[:50])
def test_an_option_the_mode_does_not_take_is_refused_before_anything_is_read(
    arguments, said, tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)  # no store, no experiments file: the refusal comes first
    result = CliRunner().invoke(app, ["report", *arguments, "--results", "nowhere"])
    assert result.exit_code == 2, result.output
    assert said in result.output
    assert list(tmp_path.iterdir()) == []


def test_every_option_of_report_belongs_to_a_mode_or_to_the_store():
    """A new option of `tscl report` needs a field of ReportOptions and a mode that takes it."""
    taken = {name for mode in MODES.values() for name in (mode.option, *mode.takes)}
    names = {f.name for f in fields(ReportOptions)}
    assert taken | _STORE_OPTIONS == names, (taken | _STORE_OPTIONS) ^ names
    # the command's parameters are the options' fields (--all and --html by their own names;
    # --list is not a report's option: it lists them)
    spelled = {"all_reports": "all", "html_page": "html"}
    parameters = {spelled.get(p, p) for p in inspect.signature(report).parameters} - {
        "list_reports"
    }
    assert parameters == names


def test_a_mode_takes_what_its_report_reads(tmp_path, monkeypatch):
    """Today's spellings still reach their modes: the thesis's own reference table needs no
    store, and --format reaches it."""
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(app, ["report", "--table", "prevwork-results", "--format", "csv"])
    assert result.exit_code == 0, result.output
    assert result.output.splitlines()[0].count(",") >= 1
