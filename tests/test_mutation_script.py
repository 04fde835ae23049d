"""scripts/maintenance/mutation.py's bookkeeping, on a SYNTHETIC mutants/ folder written here
mutmut results, never a real run): what counts as killed after `--confirm`, and which test
files a survivor is re-run against."""

import json
from pathlib import Path

from helpers import load_script


def write_mutants(folder: Path, codes: dict, confirmed: dict | None = None) -> None:
    (folder / "tscl" / "experiments").mkdir(parents=True)
    (folder / "tscl" / "experiments" / "parser.py.meta").write_text(
        json.dumps({"exit_code_by_key": codes})
    )
    if confirmed is not None:
        (folder / "confirmed.json").write_text(json.dumps(confirmed))


def test_a_survivor_that_confirmation_kills_counts_as_killed(tmp_path, capsys):
    mutation = load_script("mutation")
    codes = {"tscl.experiments.parser.x_a__mutmut_1": 1, "tscl.experiments.parser.x_a__mutmut_2": 0,
             "tscl.experiments.parser.x_a__mutmut_3": 0, "tscl.experiments.parser.x_b__mutmut_1": 33}  # fmt: skip
    write_mutants(
        tmp_path,
        codes,
        {"tscl.experiments.parser.x_a__mutmut_2": 1, "tscl.experiments.parser.x_a__mutmut_3": 0},
    )
    found = mutation.outcomes(tmp_path)["tscl/experiments/parser.py"]
    assert [mutation.outcome(found[name]) for name in codes] == [
        "killed", "killed", "survived", "no test",
    ]  # fmt: skip
    assert mutation.report(tmp_path, show=False) == 1
    table = capsys.readouterr().out.splitlines()
    # 2 killed of 3 tested (the untested one is not in the score)
    assert table[1] == "tscl/experiments/parser.py\t4\t2\t0\t1\t1\t0\t66.7%"
    assert table[-1] == "tscl.experiments.parser.x_a__mutmut_3"


def test_a_survivor_is_rerun_against_the_files_whose_tests_call_its_module(tmp_path):
    mutation = load_script("mutation")
    tests = tmp_path / "tests"
    tests.mkdir()
    for name in ("test_a.py", "test_b.py", "test_c.py", "test_new.py"):
        (tests / name).write_text("")
    stats = {"tests_by_mangled_function_name": {
        "tscl.experiments.parser.x_expand": ["tests/test_a.py::test_one", "tests/test_b.py::test_two"],
        "tscl.experiments.parser.xǁDocumentǁparse": ["tests/test_a.py::test_three"],
        "tscl.reports.build.x_build_table": ["tests/test_c.py::test_four"],
    }}  # fmt: skip
    (tmp_path / "mutmut-stats.json").write_text(json.dumps(stats))
    files = mutation.test_files_by_module(tmp_path, ["tests/test_*.py"])
    # test_new.py: in the selection, but unseen by the recording run (written since)
    assert files["tscl.experiments.parser"] == [
        "tests/test_a.py",
        "tests/test_b.py",
        "tests/test_new.py",
    ]
    assert files["tscl.reports.build"] == ["tests/test_c.py", "tests/test_new.py"]
    assert files[None] == ["tests/test_*.py"]  # a module nothing recorded: the selection


def test_confirmation_reruns_the_matching_survivors_an_earlier_one_did_not_kill(tmp_path):
    mutation = load_script("mutation")
    codes = {"tscl.experiments.parser.x_a__mutmut_1": 0, "tscl.experiments.parser.x_a__mutmut_2": 0,
             "tscl.experiments.parser.x_a__mutmut_3": 0, "tscl.experiments.parser.x_b__mutmut_1": 0,
             "tscl.experiments.parser.x_b__mutmut_2": 1, "tscl.experiments.parser.x_b__mutmut_3": 33}  # fmt: skip
    # _1 killed by an earlier confirmation, _2 survived it (a test added since may kill it)
    write_mutants(
        tmp_path,
        codes,
        {"tscl.experiments.parser.x_a__mutmut_1": 1, "tscl.experiments.parser.x_a__mutmut_2": 0},
    )
    assert mutation.to_confirm(tmp_path) == [
        "tscl.experiments.parser.x_a__mutmut_2", "tscl.experiments.parser.x_a__mutmut_3", "tscl.experiments.parser.x_b__mutmut_1",
    ]  # fmt: skip
    assert mutation.to_confirm(tmp_path, "tscl.experiments.parser.x_b*") == [
        "tscl.experiments.parser.x_b__mutmut_1"
    ]


def test_a_survivor_is_rerun_first_against_the_files_that_called_its_function(tmp_path):
    mutation = load_script("mutation")
    stats = {"tests_by_mangled_function_name": {
        "tscl.experiments.parser.x_expand": ["tests/test_c.py::test_one", "tests/test_b.py::test_two"],
    }}  # fmt: skip
    (tmp_path / "mutmut-stats.json").write_text(json.dumps(stats))
    recorded = mutation.recorded_tests(tmp_path)
    files = ["tests/test_a.py", "tests/test_b.py", "tests/test_c.py", "tests/test_d.py"]
    assert mutation.callers_first(recorded, "tscl.experiments.parser.x_expand__mutmut_3", files) == [
        "tests/test_b.py", "tests/test_c.py", "tests/test_a.py", "tests/test_d.py",
    ]  # fmt: skip
    assert (
        mutation.callers_first(recorded, "tscl.experiments.parser.x_other__mutmut_1", files)
        == files
    )
