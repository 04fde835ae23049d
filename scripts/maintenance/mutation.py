"""Mutation testing of the pure core (`make mutation`): does a green test suite mean it?

mutmut (configured in pyproject.toml, [tool.mutmut]) makes small changes ("mutants") to the
teachers, observations, GAE, the PPO loss, the CMDP step, the DSL's grid expansion and
validation, and the report statistics and cell builder, and runs the fast tests that call each
changed function. A mutant the tests do not notice ("survived") is a behaviour no test pins
down. This script runs mutmut, then prints the mutation score per module (killed out of
checked) and every surviving mutant; `--show` prints each survivor's diff.

    .venv/bin/python scripts/maintenance/mutation.py              # run (resumes an interrupted run) + report
    .venv/bin/python scripts/maintenance/mutation.py --report     # the report of the last run only
    .venv/bin/python scripts/maintenance/mutation.py --show       # ... with the diff of every survivor
    .venv/bin/python scripts/maintenance/mutation.py --recheck    # re-run mutmut on the survivors
    .venv/bin/python scripts/maintenance/mutation.py --recheck 'tscl.experiments.parser.*'   # ... of one module
    .venv/bin/python scripts/maintenance/mutation.py --confirm    # after adding tests: survivors vs every test
    .venv/bin/python scripts/maintenance/mutation.py --confirm 'tscl.experiments.parser.x__check*'   # ... some of them

mutmut runs a mutant only against the tests that called the mutated function during its first,
recording run. A module-scoped fixture calls it once, while setting up the module's first test,
so the module's later tests (the ones that check what the fixture built) are never run against
that function's mutants, and they survive although a test would catch them. Nor does mutmut run
tests written since. `--confirm` (done after every run; `--no-confirm` skips it) runs each
survivor in mutants/ against every test file of the selection that has a test calling its
module, and the files added since (the files calling its own function first), stopping at the
first failure; a failure counts as a kill ("killed by another test"); a survivor an earlier
confirmation killed is not re-run. The report's survivors are what is left. After adding tests,
run `--confirm` alone.

A full run is about 3,900 mutants (docs/testing.md's scoped runs, one per part of the core,
add up to 3,889); mutmut keeps its results in mutants/ and re-checks only the functions that
changed since. A function that no test called in the first run stays "no test" even after a
new test calls it: delete mutants/ and run again. Not in CI: it takes far longer than the
suite.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tomllib
from collections import Counter
from concurrent.futures import ThreadPoolExecutor, as_completed
from fnmatch import fnmatch
from pathlib import Path

from tscl.foundation.cpus import usable_cpus

ROOT = Path(__file__).resolve().parents[2]
MUTMUT = Path(sys.executable).parent / "mutmut"

# mutmut's exit codes per mutant (mutmut.stats.status_by_exit_code), folded to four outcomes.
KILLED = {1, 3, 37}  # a test failed (or pytest errored, or the type check caught it)
SURVIVED = {0}
TIMEOUT = {36, -24, 24, 152, 255}  # counts as killed: the mutant made a test hang
NOT_RUN = {None, 5, 33, 34}  # not checked, or no test calls the function
# {mutant: exit code} of the survivors re-run by --confirm, in mutants/
CONFIRMED = "confirmed.json"
KILLED_BY_ANOTHER_TEST = -1000  # not a mutmut code: a survivor that --confirm killed


def confirmations(mutants: Path) -> dict[str, int]:
    path = mutants / CONFIRMED
    return json.loads(path.read_text()) if path.exists() else {}


def outcomes(mutants: Path) -> dict[str, dict[str, int | None]]:
    """{module path: {mutant name: exit code}} from mutmut's .meta files, with the survivors
    that `--confirm` killed marked KILLED_BY_ANOTHER_TEST."""
    confirmed = confirmations(mutants)
    found = {}
    for meta in sorted(mutants.rglob("*.py.meta")):
        module = str(meta.relative_to(mutants)).removesuffix(".meta")
        codes = json.loads(meta.read_text())["exit_code_by_key"]
        for name, code in codes.items():
            if code in SURVIVED and confirmed.get(name) == 1:  # pytest: a test failed
                codes[name] = KILLED_BY_ANOTHER_TEST
        found[module] = codes
    return found


def outcome(code: int | None) -> str:
    if code in KILLED or code == KILLED_BY_ANOTHER_TEST:
        return "killed"
    if code in TIMEOUT:
        return "timeout"
    if code in SURVIVED:
        return "survived"
    if code in NOT_RUN:
        return "no test" if code in (5, 33) else "not run"
    return "suspicious"


def report(mutants: Path, show: bool) -> int:
    """Print the score table and the survivors; returns the number of survivors."""
    by_module = outcomes(mutants)
    if not by_module:
        print("no mutmut results in mutants/: run without --report first", file=sys.stderr)
        return 0
    print("module\tmutants\tkilled\ttimeout\tsurvived\tno test\tnot run\tscore")
    survivors: list[str] = []
    totals: Counter[str] = Counter()
    for module, codes in by_module.items():
        counts = Counter(outcome(c) for c in codes.values())
        totals.update(counts)
        checked = counts["killed"] + counts["timeout"] + counts["survived"]
        score = (counts["killed"] + counts["timeout"]) / checked if checked else float("nan")
        print(
            f"{module}\t{len(codes)}\t{counts['killed']}\t{counts['timeout']}\t"
            f"{counts['survived']}\t{counts['no test']}\t{counts['not run']}\t{score:.1%}"
        )
        survivors += [name for name, code in codes.items() if outcome(code) == "survived"]
    checked = totals["killed"] + totals["timeout"] + totals["survived"]
    if checked:
        print(
            f"all\t{sum(totals.values())}\t{totals['killed']}\t{totals['timeout']}\t"
            f"{totals['survived']}\t{totals['no test']}\t{totals['not run']}\t"
            f"{(totals['killed'] + totals['timeout']) / checked:.1%}"
        )
    print(f"\n{len(survivors)} surviving mutants" + (":" if survivors else ""))
    for name in survivors:
        if show:
            subprocess.run([str(MUTMUT), "show", name], cwd=ROOT, check=False)
        else:
            print(name)
    return len(survivors)


def test_files_by_module(mutants: Path, selection: list[str]) -> dict[str | None, list[str]]:
    """{module: the test files a survivor of it is re-run against}: every file of the selection
    with a test that called any function of the module in mutmut's recording run (a file, so
    that the tests beside a module fixture's first one are in), and every selected file that
    run did not see (added since). Key None: the whole selection, for a module not recorded."""
    found: dict[str, set[str]] = {}  # {module: files of the tests that called it}
    for function, tests in recorded_tests(mutants).items():
        module = function.rsplit(".", 1)[0]  # mangled names (x_f, xǁClassǁf) have no dots
        found.setdefault(module, set()).update(test.split("::")[0] for test in tests)
    recorded = set().union(*found.values())
    selected = [str(path.relative_to(mutants)) for name in selection
                for path in sorted(mutants.glob(name))]  # fmt: skip
    unseen = [path for path in selected if path not in recorded]
    files: dict[str | None, list[str]] = {None: selection}
    files.update({module: sorted(paths) + unseen for module, paths in found.items()})
    return files


def to_confirm(mutants: Path, pattern: str = "*") -> list[str]:
    """The survivors `--confirm` re-runs: those whose name matches `pattern`, less those an
    earlier confirmation already killed (a test that failed on a mutant still fails on it; a
    new mutmut run forgets every confirmation, since the tests may have changed)."""
    confirmed = confirmations(mutants)
    return [
        name
        for codes in outcomes(mutants).values()
        for name, code in codes.items()
        if outcome(code) == "survived" and fnmatch(name, pattern) and confirmed.get(name) != 1
    ]


def recorded_tests(mutants: Path) -> dict[str, list[str]]:
    """{mangled function: the tests that called it} from mutmut's recording run."""
    return json.loads((mutants / "mutmut-stats.json").read_text())["tests_by_mangled_function_name"]


def callers_first(
    tests_by_function: dict[str, list[str]], name: str, files: list[str]
) -> list[str]:
    """`files` with those whose tests called the mutant's own function in the recording run
    first: they are the likeliest to fail, and pytest -x stops at the first failure."""
    function = name.rsplit("__mutmut_", 1)[0]
    calling = {test.split("::")[0] for test in tests_by_function.get(function, [])}
    return sorted(files, key=lambda path: path not in calling)  # stable: the rest keep their order


def confirm(mutants: Path, pattern: str = "*", workers: int = 1) -> None:
    """Re-run every survivor `to_confirm` names against the test files that call its module
    (`test_files_by_module`, the module docstring), `workers` at a time, in mutants/, where
    mutmut's copy of the code reads MUTANT_UNDER_TEST."""
    settings = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mutmut"]
    for name in settings.get("also_copy", []):  # the tests as they are now, not as first copied
        source, copy = ROOT / name, mutants / name
        if source.is_dir():
            shutil.copytree(source, copy, dirs_exist_ok=True)
        else:
            shutil.copy2(source, copy)
    command = [sys.executable, "-m", "pytest", "-x", "-p", "no:xdist"]
    command += settings.get("pytest_add_cli_args", [])
    files = test_files_by_module(mutants, settings.get("pytest_add_cli_args_test_selection", []))
    tests_by_function = recorded_tests(mutants)
    confirmed = confirmations(mutants)
    survivors = to_confirm(mutants, pattern)

    def rerun(name: str) -> int:
        environment = {**os.environ, "MUTANT_UNDER_TEST": name, "PYTHONPATH": str(mutants)}
        module = name.rsplit(".", 1)[0]
        run = subprocess.run(
            [*command, *callers_first(tests_by_function, name, files.get(module, files[None]))],
            cwd=mutants, env=environment, capture_output=True,
        )  # fmt: skip
        return run.returncode

    with ThreadPoolExecutor(max_workers=workers) as pool:  # each worker waits on one pytest
        runs = {pool.submit(rerun, name): name for name in survivors}
        for number, done in enumerate(as_completed(runs), 1):
            name, code = runs[done], done.result()
            if code not in (0, 1):  # interrupted, a usage error, a signal: no verdict
                print(f"confirm {number}/{len(survivors)} {name}: pytest ended with "
                      f"{code}, not recorded", file=sys.stderr)  # fmt: skip
                continue
            confirmed[name] = code
            verdict = "survives every test" if code == 0 else "killed by another test"
            print(f"confirm {number}/{len(survivors)} {name}: {verdict}", file=sys.stderr)
            (mutants / CONFIRMED).write_text(json.dumps(confirmed, indent=1))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--report", action="store_true", help="only report the last run")
    parser.add_argument("--show", action="store_true", help="print each survivor's diff")
    parser.add_argument(
        "--recheck",
        nargs="?",
        const="*",
        metavar="PATTERN",
        help="re-run the last run's survivors and untested mutants (those whose name matches "
        "PATTERN, e.g. 'tscl.experiments.parser.*'; default all)",
    )
    parser.add_argument(
        "--confirm",
        nargs="?",
        const="*",
        metavar="PATTERN",
        help="re-run each survivor (whose name matches PATTERN; default all) against the test "
        "files that call its module; done after every run unless --no-confirm",
    )
    parser.add_argument("--no-confirm", action="store_true", help="skip it after a run")
    parser.add_argument(
        "--max-children",
        type=int,
        default=usable_cpus(),
        help="mutants tested at once, by mutmut and by the confirmation (default: every CPU "
        "this process may use)",
    )
    args = parser.parse_args()
    if not MUTMUT.exists():
        sys.exit("mutmut is not installed: .venv/bin/pip install -e '.[dev]'")
    ran = not args.report and not (args.confirm and not args.recheck)
    if ran:
        (ROOT / "mutants" / CONFIRMED).unlink(missing_ok=True)  # the tests may have changed
        names: list[str] = []
        if args.recheck:  # mutmut keeps a mutant's result unless it is named again
            names = [
                name
                for codes in outcomes(ROOT / "mutants").values()
                for name, code in codes.items()
                if outcome(code) in ("survived", "no test") and fnmatch(name, args.recheck)
            ]
            print(f"re-checking {len(names)} mutants", file=sys.stderr)
        run = subprocess.run(
            [str(MUTMUT), "run", "--max-children", str(args.max_children), *names],
            cwd=ROOT,
            check=False,
        )
        if run.returncode not in (0, 1):
            sys.exit(run.returncode)
    pattern = args.confirm or ("*" if ran and not args.no_confirm else None)
    if pattern:
        confirm(ROOT / "mutants", pattern, args.max_children)
    report(ROOT / "mutants", args.show)


if __name__ == "__main__":
    main()
