"""The README's numbers that tscl computes are what tscl computes (the measured ones, wall
times, are the notes' and cannot be tested)."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

from tscl.experiments.parser import load_jobs
from tscl.planning.cost import estimate, format_core_hours
from tscl.planning.selection import select

ROOT = Path(__file__).parent.parent
README = (ROOT / "README.md").read_text()


def said(pattern: str) -> tuple[str, ...]:
    found = re.search(pattern, " ".join(README.split()))
    assert found, f"the README no longer says {pattern!r}"
    return found.groups()


def test_the_smoke_grid_and_its_cost_are_what_tscl_plan_prints():
    jobs = load_jobs(ROOT / "experiments.toml", "smoke")
    count, total, football, football_hours = said(
        r"lists all (\d+) smoke jobs.*?\((\S+) in all, of which the (\d+) football jobs are (\S+):"
    )
    assert int(count) == len(jobs)
    assert format_core_hours(estimate((j.spec, 0) for j in jobs).core_hours) == total
    kicks = [j for j in jobs if j.spec.suite == "football"]
    assert int(football) == len(kicks)
    assert f"{estimate((j.spec, 0) for j in kicks).core_hours:.1f}" == football_hours


def test_the_demo_grid_is_the_size_the_readme_gives():
    (count,) = said(r"each of the 18 tasks trained alone; (\d+) jobs\)")
    makefile = (ROOT / "Makefile").read_text()
    only = re.search(r"tscl run experiments.toml --scale smoke (.*)", makefile).group(1).split()
    filters = [value for flag, value in itertools.pairwise(only) if flag == "--only"]
    assert int(count) == len(select(load_jobs(ROOT / "experiments.toml", "smoke"), filters))
