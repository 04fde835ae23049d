"""`tscl report`: a thesis table or figure, an experiment's, or every one of them, from the store."""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from tscl.cli.common import (
    ExperimentsFileOpt,
    ResultsOpt,
    app,
    fail,
    quietly_loaded,
    report_scale,
    report_version,
    require_store,
    stderr,
    stdout,
)
from tscl.experiments.spec import NO_SCALE_LABEL
from tscl.foundation.errors import UsageError
from tscl.foundation.terminal import print_table, reader_may_stop
from tscl.remote.bucket import is_bucket_url
from tscl.reports.statistic_names import PER_RUN, PER_SEED

if TYPE_CHECKING:  # the reports import matplotlib: only the commands that need them do
    from tscl.reports.catalog import Built, Report, Request


class ReportFormat(StrEnum):
    md = "md"
    latex = "latex"
    csv = "csv"


# the --stat choices: the statistics' names (tscl/reports/statistic_names.py, no scipy import)
StatisticName = StrEnum(
    "StatisticName", {name.replace("-", "_"): name for name in (*PER_SEED, *PER_RUN)}
)


def _emit(text: str, out: Path | None) -> None:
    """A report's text to `out` (atomically) or to stdout."""
    if out is None:
        with reader_may_stop():
            sys.stdout.write(text)
        return
    from tscl.foundation.atomic import atomic_write_bytes

    atomic_write_bytes(out, text.encode())
    stderr.print(f"wrote {out}")


# The options of `tscl report`; which of them each mode takes is MODES's to say.
TableOpt = Annotated[
    str | None,
    typer.Option("--table", "-t", metavar="NAME", help="The table to build (see --list)."),
]
FigureOpt = Annotated[
    str | None,
    typer.Option(
        "--figure", metavar="NAME", help="The figure to draw, as PNG and PDF (see --list)."
    ),
]
AllOpt = Annotated[
    bool,
    typer.Option("--all", help="Every table (md) and figure into --out DIR, with an index.md."),
]
ListOpt = Annotated[bool, typer.Option("--list", help="List the reports with their thesis labels.")]
ReportScaleOpt = Annotated[
    str | None,
    typer.Option(
        "--scale", "-s", metavar="NAME",
        help="Which scale's results to show ('none': jobs run without --scale). Default: the "
        "scale of the results in the store, when they are all of one.",
    ),
]  # fmt: skip
FormatOpt = Annotated[
    ReportFormat,
    typer.Option(
        "--format", "-f",
        help="md, latex or csv, for every table (--power, --compare-columns and "
        "sample-efficiency included).",
    ),
]  # fmt: skip
StatOpt = Annotated[
    StatisticName,
    typer.Option(
        "--stat",
        help="Over a cell's seeds: max (± std, the thesis's), mean or iqm (95% bootstrap CIs). "
        "Over a column's runs x tasks with stratified-bootstrap CIs (Agarwal et al. 2021): "
        "iqm-runs, mean-runs, median-runs, optimality-gap (docs/reports.md).",
    ),
]
OutOpt = Annotated[
    Path | None,
    typer.Option(
        "--out", "-o", metavar="PATH",
        help="Table: a file (default stdout). Figure: FILE (.png and .pdf). --all: a folder.",
    ),
]  # fmt: skip
StrictOpt = Annotated[
    bool, typer.Option("--strict", help="Exit 1 when any cell is missing or partial.")
]
ExplainOpt = Annotated[
    bool,
    typer.Option("--explain", help="List the jobs, seeds and rows behind every cell (on stderr)."),
]
CompareOpt = Annotated[
    str | None,
    typer.Option(
        "--compare", metavar="thesis",
        help="thesis: show the thesis's number and the difference in every cell.",
    ),
]  # fmt: skip
ThresholdOpt = Annotated[
    float,
    typer.Option(
        "--threshold",
        metavar="RETURN",
        help="sample-efficiency: the return of 'time to threshold'.",
    ),
]
ExperimentOpt = Annotated[
    str | None,
    typer.Option(
        "--experiment", "-x", metavar="NAME",
        help="Any experiment of --experiments, yours included: a table comparing whatever "
        "varies in it (a column per combination, rows total, % solved and each task), or "
        "with --figure learning-curves|teacher-sampling its figure.",
    ),
]  # fmt: skip
CompareColumnsOpt = Annotated[
    str | None,
    typer.Option(
        "--compare-columns", metavar="A,B[,C...]",
        help="With --table or --experiment: the probability that each column beats each "
        "later one (runs x tasks, stratified-bootstrap 95% CI) instead of the table.",
    ),
]  # fmt: skip
PowerOpt = Annotated[
    bool,
    typer.Option(
        "--power",
        help="How many seeds per column a t-test needs to separate each pair of "
        "neighbouring columns with 80% power: with --table at the thesis's difference, with "
        "--experiment (or a table beyond the thesis, such as teacher-zoo) at the store's own "
        "difference and spread.",
    ),
]
ProfileOpt = Annotated[
    bool,
    typer.Option(
        "--profile",
        help="With --table or --experiment and --out FILE: performance profiles (fraction of "
        "runs x tasks above each score) per column, with 95% bands.",
    ),
]
FigureOnlyOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--only", metavar="KEY=VALUE",
        help="With --figure: draw these jobs (as tscl run's --only), e.g. --figure "
        "teacher-sampling --only teacher=lp --only seed=2.",
    ),
]  # fmt: skip
AlgorithmVersionOpt = Annotated[
    int | None,
    typer.Option(
        "--algorithm-version", metavar="N",
        help="Read the rows an older tscl wrote (its tscl.ALGORITHM_VERSION), e.g. "
        "results/published/previous. Default: this tscl's version.",
    ),
]  # fmt: skip
HtmlOpt = Annotated[
    Path | None,
    typer.Option(
        "--html", metavar="DIR",
        help="With --experiment or --table: one self-contained page, DIR/index.html (the "
        "table, learning curves per task, each job's teacher sampling, the statistics "
        "with their intervals, the jobs).",
    ),
]  # fmt: skip


@dataclass(frozen=True)
class ReportOptions:
    """What `tscl report` was given, one field per option (the defaults are the options')."""

    table: str | None = None
    figure: str | None = None
    all: bool = False
    html: Path | None = None
    power: bool = False
    compare_columns: str | None = None
    profile: bool = False
    experiment: str | None = None
    format: str = "md"
    stat: str = "max"
    out: Path | None = None
    strict: bool = False
    explain: bool = False
    compare: str | None = None
    threshold: float = 0.5
    only: tuple[str, ...] = ()
    scale: str | None = None
    experiments: Path = Path("experiments.toml")
    algorithm_version: int | None = None
    results: Path = Path("results")


def _spelling(field_name: str) -> str:
    return "--" + field_name.replace("_", "-")


@dataclass(frozen=True)
class Mode:
    """One kind of report: the option that chooses it, the options it takes beside the store's
    (--scale, --results, --experiments, --algorithm-version), and how it is written."""

    option: str  # the field that chooses it ("power": --power)
    takes: frozenset[str]
    usage: str  # what an option it does not take is told
    write: Callable[[ReportOptions], None]


def _table_or_experiment(options: ReportOptions, option: str) -> None:
    if (options.table is None) == (options.experiment is None):
        raise UsageError(f"{option} takes --table NAME or --experiment NAME (one of them)")


def _page(options: ReportOptions) -> None:
    """`--html DIR`: the page of an experiment or a table (tscl/reports/page.py)."""
    from tscl.reports.page import write_page

    if (options.experiment is None) == (options.table is None):
        raise UsageError(MODES["html"].usage)
    request = _request(options)
    try:
        path = write_page(request, options.html, options.experiment, options.table)
    except OSError as error:
        raise UsageError(f"cannot write {options.html}: {error.strerror}") from None
    stderr.print(f"wrote {path}", highlight=False)


def _power(options: ReportOptions) -> None:
    from tscl.reports.catalog import power_report

    _deliver(power_report(_request(options), options.table, options.experiment), options)


def _comparison(options: ReportOptions) -> None:
    from tscl.reports.catalog import comparison_report

    option = "--profile" if options.profile else "--compare-columns"
    if options.profile and options.compare_columns is not None:
        raise UsageError("--compare-columns and --profile: one at a time")
    _table_or_experiment(options, option)
    built = comparison_report(
        _request(options), options.table, options.experiment, options.compare_columns,
        options.profile, options.out,
    )  # fmt: skip
    _deliver(built, options)


def _experiment(options: ReportOptions) -> None:
    from tscl.reports.catalog import experiment_report

    if options.figure is not None:
        _need_out(options, "--figure")
    built = experiment_report(_request(options), options.experiment, options.figure)
    _deliver(built, options)


def _all(options: ReportOptions) -> None:
    from tscl.reports.index import write_all

    _need_out(options, "--all")
    request = _request(options)
    index, empty, incomplete = write_all(request, options.out)
    stderr.print(f"wrote {index}")
    for name in empty:
        stderr.print(f"figure {name}: no data (no done job at scale {request.scale})")
    if options.strict and incomplete:
        raise typer.Exit(1)


def _catalog(kind: str, name: str) -> Report:
    from tscl.reports.catalog import reports_of

    found = reports_of(kind)
    if name not in found:
        raise UsageError(f"unknown {kind} {name!r}; {kind}s: {', '.join(found)}")
    return found[name]


def _figure(options: ReportOptions) -> None:
    from tscl.reports.catalog import FIGURE

    chosen = _catalog(FIGURE, options.figure)
    _need_out(options, "--figure")
    _deliver(chosen.build(_request(options, chosen)), options)


def _table(options: ReportOptions) -> None:
    from tscl.reports.catalog import TABLE

    chosen = _catalog(TABLE, options.table)
    _deliver(chosen.build(_request(options, chosen)), options)


_TABLE_OUTPUT = frozenset({"format", "out"})
_CELLS = frozenset({"stat", "strict", "explain"})
# The modes, the first whose option is given wins; each takes only its own options.
MODES: dict[str, Mode] = {
    mode.option: mode
    for mode in (
        Mode("html", frozenset({"table", "experiment", "stat"}),
             "--html DIR takes --experiment NAME or --table NAME, and --stat (the page has "
             "the figures, the comparisons and the power itself)",
             _page),
        Mode("power", frozenset({"table", "experiment", *_TABLE_OUTPUT}),
             "--power takes --table NAME or --experiment NAME, --format and --out", _power),
        Mode("compare_columns", frozenset({"table", "experiment", "profile", *_TABLE_OUTPUT}),
             "--compare-columns takes --table NAME or --experiment NAME, --format and --out",
             _comparison),
        Mode("profile", frozenset({"table", "experiment", "out", "strict"}),
             "--profile takes --table NAME or --experiment NAME, --out FILE and --strict",
             _comparison),
        Mode("experiment", frozenset({"figure", "only", *_TABLE_OUTPUT, *_CELLS}),
             "--experiment builds its own table (leave out --table and --all) and takes "
             "--figure, --format, --out, --stat, --strict, --explain", _experiment),
        Mode("all", frozenset({"out", "stat", "strict", "threshold"}),
             "--all takes --out DIR, --stat, --strict and --threshold", _all),
        Mode("figure", frozenset({"out", "only", "strict"}),
             "--figure takes --out FILE, --only and --strict", _figure),
        Mode("table", frozenset({"compare", "threshold", *_TABLE_OUTPUT, *_CELLS}),
             "--table takes --format, --out, --stat, --strict, --explain, --compare and "
             "--threshold", _table),
    )
}  # fmt: skip
_STORE_OPTIONS = frozenset({"scale", "results", "experiments", "algorithm_version"})


def _mode(options: ReportOptions) -> Mode:
    """The mode `options` choose, once it is sure that it takes every option given."""
    mode = next(m for name, m in MODES.items() if getattr(options, name) not in (None, False))
    taken = mode.takes | _STORE_OPTIONS | {mode.option}
    given = [f.name for f in fields(options) if getattr(options, f.name) != f.default]
    extra = [name for name in given if name not in taken]  # in the options' order
    if "only" in extra:
        raise UsageError(
            "--only chooses the jobs of a figure (e.g. --figure teacher-sampling --only "
            "teacher=lp --only seed=2); a table shows every job its cells declare"
        )
    if extra:
        raise UsageError(f"{mode.usage}; not {', '.join(map(_spelling, extra))}")
    if options.only and mode.option == "experiment" and options.figure is None:
        raise UsageError("--only chooses the jobs of a figure: add --figure NAME")
    if options.compare not in (None, "thesis"):
        raise UsageError(f"--compare {options.compare!r}: the only comparison is 'thesis'")
    return mode


def _need_out(options: ReportOptions, option: str) -> None:
    if options.out is None:
        raise UsageError(f"{option} needs --out (a file name for a figure, a folder for --all)")


def _request(options: ReportOptions, chosen: Report | None = None) -> Request:
    """The jobs, store and rendering a report reads: the experiments file's jobs at the
    store's scale and algorithm version (none for the thesis's own numbers)."""
    from tscl.reports.catalog import Request

    if chosen is not None and not chosen.needs_store:
        return Request((), options.results, NO_SCALE_LABEL, format=options.format)
    require_store(options.results)
    scale = report_scale(options.results, options.scale)
    version = report_version(options.results, options.algorithm_version)
    if not options.experiments.is_file():
        raise UsageError(
            f"--experiments {options.experiments}: no such file. A report finds its jobs in "
            "the experiments file that declares them: pass yours with --experiments FILE (the "
            "default is experiments.toml in the current folder)"
        )
    request = Request(
        quietly_loaded(options.experiments, scale, version), options.results, scale,
        stat=options.stat, format=options.format, threshold=options.threshold,
        compare=options.compare == "thesis", experiments_file=str(options.experiments),
    )  # fmt: skip
    if options.only:
        from tscl.planning.selection import select

        request = replace(request, jobs=tuple(select(request.jobs, options.only)), selected=True)
    return request


def _deliver(built: Built, options: ReportOptions) -> None:
    """A built report to its file (a figure: .png and .pdf) or stdout, its notes to stderr;
    exit 1 under --strict when it is incomplete."""
    if built.figure is not None:
        from tscl.reports.figures import save

        assert options.out is not None
        try:
            written = save(built.figure, options.out)
        except OSError as error:
            raise UsageError(f"cannot write {options.out}: {error.strerror}") from None
        for path in written:
            stderr.print(f"wrote {path}")
    else:
        _emit(built.text, options.out)
        if options.explain and built.explanation:  # stderr: stdout stays the table alone
            sys.stderr.write(built.explanation)
    stderr.print(built.notes, highlight=False, end="")
    if options.strict and built.incomplete:
        raise typer.Exit(1)


def _list_reports() -> None:
    from tscl.reports.catalog import REPORTS

    listing = [(r.name, r.kind, r.label, r.title) for r in REPORTS.values()]
    print_table(["report", "kind", "thesis label", "title"], listing, stdout, whole=["report"])


@app.command()
def report(
    table: TableOpt = None,
    figure: FigureOpt = None,
    all_reports: AllOpt = False,
    list_reports: ListOpt = False,
    scale: ReportScaleOpt = None,
    format: FormatOpt = ReportFormat.md,
    stat: StatOpt = StatisticName.max,
    out: OutOpt = None,
    strict: StrictOpt = False,
    explain: ExplainOpt = False,
    experiments: ExperimentsFileOpt = Path("experiments.toml"),
    compare: CompareOpt = None,
    threshold: ThresholdOpt = 0.5,
    experiment: ExperimentOpt = None,
    compare_columns: CompareColumnsOpt = None,
    power: PowerOpt = False,
    profile: ProfileOpt = False,
    only: FigureOnlyOpt = None,
    algorithm_version: AlgorithmVersionOpt = None,
    html_page: HtmlOpt = None,
    results: ResultsOpt = "results",
) -> None:
    """Regenerate a thesis table or figure from the store, saying exactly which cells are missing.

    Cells are the thesis's (rows, columns, best value per row in bold); a missing or partial cell
    says so, and the summary on stderr gives the `tscl run` that fills it. What to build is
    chosen by --table, --figure, --experiment, --all, --power, --compare-columns, --profile or
    --html; an option the chosen report does not read is refused (exit 2) with the options it
    takes.

    \b
    Examples:
      tscl report --list
      tscl report --table gridworld-best --scale smoke
      tscl report --table gridworld-transfer --stat iqm --compare thesis
      tscl report --figure transfer-learning-curves --out figures/curves
      tscl report --all --out reports/
      tscl report --experiment my-curriculum --experiments mine.toml --stat iqm
      tscl report --experiment my-curriculum --experiments mine.toml --figure learning-curves --out curves
      tscl report --table gridworld-best --stat iqm-runs
      tscl report --table gridworld-best --compare-columns CMDP,LP,Uniform
      tscl report --table gridworld-best --profile --out figures/profiles
      tscl report --table gridworld-transfer --power
      tscl report --experiment my-curriculum --experiments mine.toml --power
      tscl report --figure teacher-sampling --only teacher=ppo --only seed=2 --out sampling
      tscl report --table gridworld-best --results results/published/previous \\
          --algorithm-version 2
      tscl report --experiment my-curriculum --experiments mine.toml --html report/
    """
    options = ReportOptions(
        table=table, figure=figure, all=all_reports, html=html_page, power=power,
        compare_columns=compare_columns, profile=profile, experiment=experiment,
        format=format.value, stat=stat.value, out=out, strict=strict, explain=explain,
        compare=compare, threshold=threshold, only=tuple(only or ()), scale=scale,
        experiments=experiments, algorithm_version=algorithm_version, results=Path(results),
    )  # fmt: skip
    if list_reports or not any(getattr(options, name) not in (None, False) for name in MODES):
        _list_reports()
        return
    try:
        if is_bucket_url(results):  # its rows, brought into the local cache now
            from tscl.remote.location import readable

            options = replace(options, results=readable(results))
        _mode(options).write(options)
    except UsageError as error:
        raise fail(error) from None
