"""The thesis's claims about its grid-world results, answered one by one from a store.

Each claim is the thesis's sentence with its section, the comparison that tests it on the tables
of tscl/reports/tables.py, and the metric the thesis uses for it (a column's best run's total,
its spread over seeds, a task's best run). An answer gives the thesis's own evidence (its
transcribed numbers), the store's, the statistic that says whether 3 seeds separate the two
sides (P(X > Y) over runs x tasks with its 95% stratified-bootstrap interval, Agarwal et al.
2021) and a verdict:

- reproduced: the store's numbers say what the sentence says, and the seeds separate the sides;
- not reproduced: they say the opposite, and the seeds separate the sides;
- cannot be told apart at N seeds: the interval holds 0.5, whichever way the numbers lean;
- not measured yet: a job the comparison needs is not done (the answer names how many).

A claim of a column being better than *the best* of others (the thesis's CMDP teacher against
its baselines' best configurations) fails for good once it fails against one measured
configuration: the jobs still to run can only add runs to the other side. Elsewhere a missing
job leaves the claim not measured.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tscl.experiments.spec import PlannedJob
from tscl.reports.build import TableResult, build_table, column_run_scores
from tscl.reports.statistics import (
    Estimate,
    probability_interval,
    probability_of_improvement,
    resamples_both,
)
from tscl.reports.tables import TABLES
from tscl.reports.thesis import thesis_cells

REPRODUCED = "reproduced"
NOT_REPRODUCED = "not reproduced"
NOT_MEASURED = "not measured yet"


def unresolved(seeds: int) -> str:
    return f"cannot be told apart at {seeds} seeds"


@dataclass(frozen=True)
class Answer:
    thesis: str  # the thesis's evidence
    tscl: str  # the store's
    statistic: str  # "P(CMDP > Thompson) = 0.21 [0.17, 0.26]", or "" where none applies
    verdict: str
    missing: tuple[str, ...] = ()  # the jobs a "not measured yet" still needs


@dataclass(frozen=True)
class Claim:
    sentence: str  # quoted from the thesis
    section: str  # where: "4.2.2 Results Overview"
    answer: Callable[[Evidence], Answer]


class Evidence:
    """One store's tables and runs, computed once each."""

    def __init__(self, jobs: Sequence[PlannedJob], results: Path | str, scale: str):
        self.jobs, self.results, self.scale = jobs, Path(results), scale

    @functools.cache  # noqa: B019  (one Evidence per page; it lives as long as its answers)
    def table(self, name: str) -> TableResult:
        return build_table(TABLES[name], self.jobs, self.results, self.scale, "max")

    @functools.cache  # noqa: B019
    def runs(self, name: str) -> dict[tuple[str, str], dict[str, list[float]]]:
        """{(block, column): {task: its runs' scores}} of table `name` (its chosen
        configurations, for a best-configuration table)."""
        return column_run_scores(TABLES[name], self.jobs, self.results, self.scale)

    def value(self, name: str, block: str, row: str, column: str) -> float | None:
        found = self.table(name).cell(block, row, column).aggregate
        return None if found is None else found.value

    def missing(self, name: str, block: str, columns: Sequence[str]) -> tuple[str, ...]:
        """The jobs not done that the total of `columns` needs (and, for a best-configuration
        column, the jobs of the configurations it has yet to compare)."""
        table = self.table(name)
        found: dict[str, None] = {}
        for column in columns:
            cell = table.cell(block, "total", column)
            if not cell.applicable:  # a column of one job per task (None): its solved row's
                cell = table.cell(block, "solved", column)
            found.update(dict.fromkeys(j for j in cell.needed if j not in cell.used))
            if (choice := table.choices.get((block, column))) is not None:
                found.update(dict.fromkeys(choice.missing))
        return tuple(found)

    def seeds(self, name: str, block: str, column: str) -> int:
        return len(self.table(name).cell(block, "total", column).seeds)


def _thesis(name: str, block: str, row: str, column: str) -> float | None:
    return thesis_cells(name).get((block, row, column), (None, None))[0]


def _improvement(x: dict[str, list[float]], y: dict[str, list[float]]) -> Estimate | None:
    if not x or not y or not all(x.values()) or not all(y.values()) or not resamples_both(x, y):
        return None
    return probability_of_improvement(x, y)


def _separated(found: Estimate | None) -> bool:
    return found is not None and (found.low > 0.5 or found.high < 0.5)


def _p_text(x: str, y: str, found: Estimate | None) -> str:
    if found is None:
        return ""
    return f"P({x} > {y}) = {found.value:.2f} {probability_interval(found)}"


def _total_text(values: dict[str, float | None], unit: str = "") -> str:
    return ", ".join(
        f"{column} {'–' if value is None else f'{value:.2f}{unit}'}"
        for column, value in values.items()
    )


# Each kind of claim is a top-level verdict function, `verdict(evidence, *its parameters)`,
# and a factory of claims of that kind (`_kind`), which CLAIMS calls with the parameters: a
# verdict written as a closure inside its factory would run under the tests but count, for
# mutation testing, as the factory's code, which only the import calls (docs/testing.md,
# "Mutation testing").


def _kind(verdict: Callable[..., Answer]) -> Callable[..., Callable[[Evidence], Answer]]:
    """The factory of claims judged by `verdict`: its parameters bound, the evidence to come."""

    def claim(*parameters: Any, **named: Any) -> Callable[[Evidence], Answer]:
        return lambda evidence: verdict(evidence, *parameters, **named)

    return claim


def _above_all_answer(
    evidence: Evidence,
    name: str,
    block: str,
    x: str,
    others: Sequence[str],
    below: bool = False,
    others_are_best: bool = False,
    thesis_block: str | None = None,
) -> Answer:
    """ "X is above (or, `below`, below) every one of `others`" on table `name`'s block: by
    each column's best run's total (the thesis's metric), separated or not by P(X > Y) over
    runs x tasks against the closest of them. `others_are_best`: the others are their teachers'
    best configurations, so a failure against a measured one is final (module docstring)."""
    thesis_name = "gridworld-best" if name == "gridworld-best" else name
    columns = (x, *others)
    theirs = {c: _thesis(thesis_name, thesis_block or block, "total", c) for c in columns}
    ours = {c: evidence.value(name, block, "total", c) for c in columns}
    missing = evidence.missing(name, block, columns)
    measured = [c for c in others if ours[c] is not None]
    runs = evidence.runs(name)
    thesis_text = _total_text(theirs)
    if ours[x] is None or not measured:
        return Answer(thesis_text, _total_text(ours), "", NOT_MEASURED, missing)
    holds = all((ours[x] < ours[c]) if below else (ours[x] > ours[c]) for c in measured)
    # the strongest rival (the lowest, for `below`): the closest pair where the claim
    # holds, the clearest contradiction where it does not
    closest = (min if below else max)(measured, key=lambda c: ours[c])
    found = _improvement(runs[(block, x)], runs[(block, closest)])
    statistic = _p_text(x, closest, found)
    seeds = min(evidence.seeds(name, block, c) for c in (x, closest))
    if not _separated(found):
        verdict = unresolved(seeds)
    elif holds == ((found.value < 0.5) if below else (found.value > 0.5)):
        verdict = REPRODUCED if holds else NOT_REPRODUCED
    else:  # the best runs and the runs x tasks disagree: not a verdict either way
        verdict = unresolved(seeds)
    if missing and not (verdict == NOT_REPRODUCED and others_are_best and not below):
        verdict = NOT_MEASURED
    return Answer(thesis_text, _total_text(ours), statistic, verdict, missing)


_above_all = _kind(_above_all_answer)


def _per_task_answer(
    evidence: Evidence, tasks: Sequence[str], x: str, others: Sequence[str], x_wins: bool
) -> Answer:
    """ "On each of `tasks`, X is better (`x_wins`; else worse) than the best of `others`" on
    the best-results table: its cells, each task's run x tasks P for the closest column."""
    name = "gridworld-best"
    theirs, ours, held, statistics, separated = [], [], [], [], []
    runs = evidence.runs(name)
    for task in tasks:
        rival_thesis = max(others, key=lambda c: _thesis(name, "", task, c) or 0.0)
        theirs.append(f"{task}: {x} {_thesis(name, '', task, x):.2f}, "
                      f"{rival_thesis} {_thesis(name, '', task, rival_thesis):.2f}")  # fmt: skip
        values = {c: evidence.value(name, "", task, c) for c in (x, *others)}
        if any(v is None for v in values.values()):
            continue
        rival = max(others, key=lambda c: values[c])
        ours.append(f"{task}: {x} {values[x]:.2f}, {rival} {values[rival]:.2f}")
        held.append(values[x] > values[rival] if x_wins else values[x] < values[rival])
        found = _improvement({task: runs[("", x)][task]}, {task: runs[("", rival)][task]})
        separated.append(_separated(found))
        if found is not None:
            statistics.append(f"{task}: {_p_text(x, rival, found)}")
    missing = evidence.missing(name, "", (x, *others))
    if len(held) < len(tasks):
        return Answer("; ".join(theirs), "; ".join(ours), "; ".join(statistics),
                      NOT_MEASURED, missing)  # fmt: skip
    seeds = 3
    if all(held) and all(separated):
        verdict = REPRODUCED
    elif any(not h and s for h, s in zip(held, separated, strict=True)):
        verdict = NOT_REPRODUCED + f" ({sum(held)} of {len(tasks)} tasks hold)"
    else:
        verdict = unresolved(seeds)
    if missing and not verdict.startswith(NOT_REPRODUCED):
        verdict = NOT_MEASURED
    return Answer("; ".join(theirs), "; ".join(ours), "; ".join(statistics), verdict, missing)


_per_task = _kind(_per_task_answer)


def _lower_spread_answer(
    evidence: Evidence, name: str, lower: str, higher: str, columns: Sequence[str]
) -> Answer:
    """ "The total has a lower standard deviation over seeds in block `lower` than in `higher`",
    for each of `columns`; per column the two standard deviations (3 seeds give no useful
    interval for a spread, so the verdict counts the columns only)."""
    thesis = thesis_cells(name)
    theirs = [
        f"{c}: {thesis[(lower, 'total', c)][1]:.2f} vs {thesis[(higher, 'total', c)][1]:.2f}"
        for c in columns
    ]
    table = evidence.table(name)
    ours, held = [], []
    for column in columns:
        a, b = (table.cell(block, "total", column).aggregate for block in (lower, higher))
        if a is None or b is None or a.spread is None or b.spread is None:
            continue
        ours.append(f"{column}: {a.spread:.2f} vs {b.spread:.2f}")
        held.append(a.spread < b.spread)
    missing = tuple(
        dict.fromkeys(j for block in (lower, higher)
                      for j in evidence.missing(name, block, columns))
    )  # fmt: skip
    if len(held) < len(columns) or missing:
        return Answer("; ".join(theirs), "; ".join(ours), "", NOT_MEASURED, missing)
    verdict = REPRODUCED if all(held) else NOT_REPRODUCED + f" ({sum(held)} of {len(held)})"
    return Answer("; ".join(theirs), "; ".join(ours), "standard deviations of the total",
                  verdict)  # fmt: skip


_lower_spread = _kind(_lower_spread_answer)


def _not_told_apart_answer(evidence: Evidence, name: str, block: str, x: str, y: str) -> Answer:
    """ "X is very similar to Y": the claim holds when 3 seeds cannot tell them apart."""
    theirs = _total_text({c: _thesis(name, block, "total", c) for c in (x, y)})
    ours = {c: evidence.value(name, block, "total", c) for c in (x, y)}
    missing = evidence.missing(name, block, (x, y))
    runs = evidence.runs(name)
    if missing or any(v is None for v in ours.values()):
        return Answer(theirs, _total_text(ours), "", NOT_MEASURED, missing)
    found = _improvement(runs[(block, x)], runs[(block, y)])
    verdict = NOT_REPRODUCED if _separated(found) else REPRODUCED
    return Answer(theirs, _total_text(ours), _p_text(x, y, found), verdict)


_not_told_apart = _kind(_not_told_apart_answer)


def _best_in_row_answer(
    evidence: Evidence, name: str, block: str, winners: Sequence[str], columns: Sequence[str]
) -> Answer:
    """ "The best results are obtained with `winners`": they are the top len(winners) of
    `columns` by best-run total, each separated from the best of the rest."""
    theirs = _total_text({c: _thesis(name, block, "total", c) for c in columns})
    ours = {c: evidence.value(name, block, "total", c) for c in columns}
    missing = evidence.missing(name, block, columns)
    if missing or any(v is None for v in ours.values()):
        return Answer(theirs, _total_text(ours), "", NOT_MEASURED, missing)
    ranked = sorted(columns, key=lambda c: -ours[c])  # type: ignore[operator]
    rest = [c for c in ranked if c not in winners]
    weakest = min(winners, key=lambda c: ours[c])  # type: ignore[arg-type]
    found = _improvement(
        evidence.runs(name)[(block, weakest)], evidence.runs(name)[(block, rest[0])]
    )
    holds = set(ranked[: len(winners)]) == set(winners)
    if not _separated(found):
        verdict = unresolved(3)
    else:
        verdict = REPRODUCED if holds and found.value > 0.5 else NOT_REPRODUCED
    return Answer(theirs, _total_text(ours), _p_text(weakest, rest[0], found), verdict)


_best_in_row = _kind(_best_in_row_answer)


BASELINE_COLUMNS = ("Uniform", "LP", "Thompson", "Window")
POLICY_OBSERVATIONS = ("RH", "PTR", "LP", "ALP", "EMA", "FS-EMA")
# the thesis's None column is best on these 8 tasks (in bold), its "8 out of 19"
NONE_BEST = ("Empty-5x5", "Empty-6x6", "Empty-8x8", "FourRooms", "DoorKey-5x5", "DoorKey-6x6",
             "DoorKey-8x8", "KeyCorridor-S3R1")  # fmt: skip
CURRICULUM_COLUMNS = (*BASELINE_COLUMNS, "CMDP")


def _pairwise_answer(
    evidence: Evidence, name: str, pairs: Sequence[tuple[str, str, str, str]]
) -> Answer:
    """ "X (in block a) is above Y (in block b)" for each (a, X, b, Y) of `pairs`, on the
    thesis's metric; the first pair that fails decides, each pair's P over runs x tasks."""
    theirs, ours, statistics, verdicts, missing = [], [], [], [], []
    for a, x, b, y in pairs:
        tx, ty = _thesis(name, a, "total", x), _thesis(name, b, "total", y)
        theirs.append(f"{x} {a.lower()} {tx:.2f} vs {b.lower()} {ty:.2f}")
        vx, vy = evidence.value(name, a, "total", x), evidence.value(name, b, "total", y)
        missing += evidence.missing(name, a, (x,)) + evidence.missing(name, b, (y,))
        if vx is None or vy is None:
            verdicts.append(NOT_MEASURED)
            continue
        ours.append(f"{x} {a.lower()} {vx:.2f} vs {b.lower()} {vy:.2f}")
        found = _improvement(evidence.runs(name)[(a, x)], evidence.runs(name)[(b, y)])
        statistics.append(_p_text(f"{x} {a.lower()}", f"{y} {b.lower()}", found))
        holds = vx > vy
        verdicts.append(
            unresolved(3) if not _separated(found)
            else REPRODUCED if holds == (found.value > 0.5) and holds
            else NOT_REPRODUCED if holds == (found.value > 0.5) else unresolved(3)
        )  # fmt: skip
    missing = tuple(dict.fromkeys(missing))
    if NOT_MEASURED in verdicts or missing:
        verdict = NOT_MEASURED
    elif NOT_REPRODUCED in verdicts:
        verdict = NOT_REPRODUCED + f" ({verdicts.count(REPRODUCED)} of {len(pairs)} pairs hold)"
    elif all(v == REPRODUCED for v in verdicts):
        verdict = REPRODUCED
    else:
        verdict = unresolved(3)
    return Answer("; ".join(theirs), "; ".join(ours), "; ".join(s for s in statistics if s),
                  verdict, missing)  # fmt: skip


_pairwise = _kind(_pairwise_answer)


def _with_solved_answer(
    evidence: Evidence, answer: Callable[[Evidence], Answer], name: str, columns: Sequence[str]
) -> Answer:
    """`answer`, its evidence followed by each column's % environments solved (the claim's
    second measure; the verdict stays the total's)."""
    found = answer(evidence)
    theirs = {c: _thesis(name, "", "solved", c) for c in columns}
    ours = {c: evidence.value(name, "", "solved", c) for c in columns}

    def percent(values: dict[str, float | None]) -> str:
        return "; solved: " + ", ".join(
            f"{c} {'–' if v is None else f'{v:.0%}'}" for c, v in values.items()
        )

    return Answer(found.thesis + percent(theirs), found.tscl + percent(ours),
                  found.statistic, found.verdict, found.missing)  # fmt: skip


_with_solved = _kind(_with_solved_answer)


CLAIMS = (
    Claim(
        "Comparing the best CMDP agent to the best baseline agents we see, the CMDP agent "
        "outperforms the baselines regarding the total mean return and percentage of solved "
        "environments.",
        "4.2.2 Results Overview",
        _with_solved(
            _above_all("gridworld-best", "", "CMDP", BASELINE_COLUMNS, others_are_best=True),
            "gridworld-best",
            ("CMDP", *BASELINE_COLUMNS),
        ),
    ),
    Claim(
        "Overall, using no curriculum results in a higher average return on 8 out of the 19 "
        "tested tasks.",
        "4.2.2 Results Overview",
        _per_task(NONE_BEST, "None", CURRICULUM_COLUMNS, x_wins=True),
    ),
    Claim(
        "In contrast, curriculum learning agents outperform standard RL agents in more complex "
        "tasks such as Empty-16x16, DoorKey16x16, and KeyCorridor-S6R3.",
        "4.2.2 Results Overview",
        _per_task(
            ("Empty-16x16", "DoorKey-16x16", "KeyCorridor-S6R3"),
            "None",
            CURRICULUM_COLUMNS,
            x_wins=False,
        ),
    ),
    Claim(
        "In general, sampling environments with the highest learning progress estimate yields "
        "the strongest baseline results. (Policy transfer, the thesis's evidence.)",
        "4.2.3 Transfer Method",
        _above_all(
            "gridworld-transfer-baselines", "Policy", "LP", ("Uniform", "Thompson", "Window")
        ),
    ),
    Claim(
        "While uniformly sampling environments is a strong baseline, it still shows the worst "
        "performance across the baselines. (Policy transfer.)",
        "4.2.3 Transfer Method",
        _above_all(
            "gridworld-transfer-baselines",
            "Policy",
            "Uniform",
            ("LP", "Thompson", "Window"),
            below=True,
        ),
    ),
    Claim(
        "All agents with policy transfer surpass agents with reward shaping or the combined "
        "knowledge transfer. (The four baselines.)",
        "4.2.3 Transfer Method",
        _pairwise(
            "gridworld-transfer-baselines",
            [
                (p, c, o, c)
                for c in BASELINE_COLUMNS
                for p, o in (("Policy", "Reward"), ("Policy", "Both"))
            ],
        ),
    ),
    Claim(
        "All agents with policy transfer surpass agents with reward shaping or the combined "
        "knowledge transfer. (The PPO teacher's six observations.)",
        "4.2.3 Transfer Method",
        _pairwise(
            "gridworld-transfer",
            [
                (p, c, o, c)
                for c in POLICY_OBSERVATIONS
                for p, o in (("Policy", "Reward"), ("Policy", "Both"))
            ],
        ),
    ),
    Claim(
        "The Thompson sampling experiment with reward transfer is interesting. This is the only "
        "experiment where the knowledge transfer with a reward signal surpassed agents with a "
        "policy transfer.",
        "4.2.3 Transfer Method",
        _pairwise("gridworld-transfer-baselines", [("Reward", "Thompson", "Policy", "Thompson")]),
    ),
    Claim(
        "The best results are obtained using the PTR, EMA, and LP observations with a policy "
        "transfer.",
        "4.2.3 Transfer Method",
        _best_in_row(
            "gridworld-transfer", "Policy", ("PTR", "EMA", "LP"), (*POLICY_OBSERVATIONS, "PCA")
        ),
    ),
    Claim(
        "Using the reward history (RH) is significantly worse than the other observation types "
        "when using policy transfer.",
        "4.2.3 Transfer Method",
        _above_all(
            "gridworld-transfer", "Policy", "RH", ("PTR", "LP", "ALP", "EMA", "FS-EMA"), below=True
        ),
    ),
    Claim(
        "The results of the experiments with PCA observation space are very similar to the "
        "uniform baseline results. (Policy transfer: PCA against Uniform.)",
        "4.2.3 Transfer Method",
        lambda evidence: _pca_like_uniform(evidence),
    ),
    Claim(
        "The reported total mean return has a lower standard deviation over three different "
        "random seeds when using the source task reward instead of the target reward.",
        "4.2.4 Teacher Reward Signal",
        _lower_spread("gridworld-teacher-reward", "Source", "Target", POLICY_OBSERVATIONS),
    ),
    Claim(
        "For all observation types, the reported results are better when using the source task "
        "reward except for the RH experiments.",
        "4.2.4 Teacher Reward Signal",
        _pairwise(
            "gridworld-teacher-reward",
            [("Source", c, "Target", c) for c in POLICY_OBSERVATIONS if c != "RH"],
        ),
    ),
    Claim(
        "Because of the highest total mean return combined with a relatively small standard "
        "deviation, we propose to use an alpha value of 0.5.",
        "4.2.5 Choosing Alpha for Exponential Moving Average",
        _above_all("gridworld-alpha", "", "0.5", ("0.1", "0.3", "0.7", "0.9")),
    ),
    Claim(
        "The MLP architecture is superior to the LSTM architecture for all experiments except "
        "the RH observation type.",
        "A.5 MLP vs. LSTM Teacher Model",
        _pairwise("teacher-mlp-vs-lstm", [("MLP", c, "LSTM", c) for c in ("PTR", "ALP", "FS-EMA")]),
    ),
)


def _pca_like_uniform(evidence: Evidence) -> Answer:
    """PCA (the PPO teacher's, policy transfer) against Uniform (policy transfer): two tables."""
    pca = ("gridworld-transfer", "Policy", "PCA")
    uniform = ("gridworld-transfer-baselines", "Policy", "Uniform")
    theirs = f"PCA {_thesis(*pca[:2], 'total', pca[2]):.2f}, Uniform {_thesis(*uniform[:2], 'total', uniform[2]):.2f}"
    values = [evidence.value(t, b, "total", c) for t, b, c in (pca, uniform)]
    missing = evidence.missing(*pca[:2], (pca[2],)) + evidence.missing(*uniform[:2], (uniform[2],))
    ours = _total_text({"PCA": values[0], "Uniform": values[1]})
    if missing or None in values:
        return Answer(theirs, ours, "", NOT_MEASURED, missing)
    found = _improvement(evidence.runs(pca[0])[pca[1:]], evidence.runs(uniform[0])[uniform[1:]])
    verdict = NOT_REPRODUCED if _separated(found) else REPRODUCED
    return Answer(theirs, ours, _p_text("PCA", "Uniform", found), verdict)


def answer_all(
    jobs: Sequence[PlannedJob], results: Path | str, scale: str
) -> list[tuple[Claim, Answer]]:
    evidence = Evidence(jobs, results, scale)
    return [(claim, claim.answer(evidence)) for claim in CLAIMS]
