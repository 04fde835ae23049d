"""What the `tscl` commands share: the Typer application, its consoles, the options several
commands take, and the checks of a results folder and an experiments file. Data goes to stdout,
logs and progress to stderr; bad input exits with code 2 (full traceback with --debug)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.text import Text

from tscl import __version__
from tscl.foundation.errors import UsageError


class _App(typer.Typer):
    """The Typer app, with a results folder (or an output file) that refuses a write ending in
    one line and exit code 3 instead of a traceback, whichever command and whichever process (a
    worker, a Ray task) met it."""

    def __call__(self, *args, **kwargs):
        from tscl.foundation.errors import UNWRITABLE_EXIT, StoreUnwritable, is_unwritable

        try:
            return super().__call__(*args, **kwargs)
        except (StoreUnwritable, OSError) as error:
            if (isinstance(error, OSError) and not is_unwritable(error)) or state["debug"]:
                raise
            if isinstance(error, OSError):
                error = StoreUnwritable.from_os_error(error, "the results folder")
            from tscl.remote.bucket import BUCKET_ADVICE, BucketUnreachable

            advice = BUCKET_ADVICE if isinstance(error, BucketUnreachable) else _UNWRITABLE_ADVICE
            stderr.print(
                Text.assemble(("error:", "bold red"), f" {error}. {advice}"), highlight=False
            )
            sys.exit(UNWRITABLE_EXIT)


# What the line of a refused write says after the path and the error.
_UNWRITABLE_ADVICE = (
    "Nothing finished was lost; once the disk has room or the folder is writable, run the same "
    "command again: every unfinished job resumes from its last checkpoint"
)

app = _App(
    help="Teacher-student curriculum learning: declare experiments as TOML grids, run them as "
    "deterministic resumable jobs, query the Parquet results with SQL.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # Plain click help: no Rich markup, which ate "[scale.NAME]" and "'tscl[ray]'" from the help
    # text, and no "<bool>"-style type labels on flags.
    rich_markup_mode=None,
)
# no markup: messages carry TOML tables, extras and paths in brackets ("[scale.NAME]",
# "'tscl[stats]'"), which Rich would take for style tags and drop
stdout = Console(soft_wrap=True, markup=False)
stderr = Console(stderr=True, soft_wrap=True, markup=False)
state = {"debug": False}

FileArg = Annotated[
    Path, typer.Argument(metavar="FILE", help="The experiments file, e.g. experiments.toml.")
]
ScaleOpt = Annotated[
    str | None,
    typer.Option(
        "--scale",
        "-s",
        metavar="NAME",
        help="Budget preset: tscl's smoke, mini or thesis (for any file), or one of the file's "
        "own [scale.NAME] tables. Without it the file's own values run and the jobs are "
        "labelled scale 'none'.",
    ),
]
OnlyOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--only",
        metavar="KEY=VALUE",
        help="Keep jobs with KEY=VALUE (experiment, job, or any parameter such as task, seed, "
        "student.learning_rate). Repeat a key for any of several values; different keys must all match.",
    ),
]
# A folder, or s3://BUCKET/PREFIX (docs/cluster.md): a str, since a Path would fold the `//`;
# tscl.remote.location.as_results turns it into what the store functions take.
ResultsOpt = Annotated[
    str,
    typer.Option(
        "--results", "-r", metavar="FOLDER",
        help="The results folder, or s3://BUCKET/PREFIX on object storage (docs/cluster.md).",
    ),
]  # fmt: skip
ExperimentsFileOpt = Annotated[
    Path,
    typer.Option(
        "--experiments", metavar="FILE", help="The experiments file that declares the jobs."
    ),
]


def fail(error: Exception) -> typer.Exit:
    if state["debug"]:
        raise error
    stderr.print(Text.assemble(("error:", "bold red"), f" {error}"), highlight=False)
    return typer.Exit(2)


def _version(value: bool) -> None:
    if value:
        stdout.print(f"tscl {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    debug: Annotated[bool, typer.Option("--debug", help="Show full tracebacks.")] = False,
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
) -> None:
    state["debug"] = debug


def check_results_folder(results: Path) -> None:
    if results.exists() and not results.is_dir():
        raise UsageError(f"--results {results}: expected a folder, found a file")


def require_store(results: Path) -> None:
    """A store to read: the folder exists and holds at least one job."""
    from tscl.job.store import job_dirs

    check_results_folder(results)
    if not results.exists():
        raise UsageError(
            f"--results {results}: no such folder; `tscl run` creates it, or pass the folder "
            "that holds your results"
        )
    if not job_dirs(results):
        raise UsageError(f"--results {results}: holds no results (no jobs/ folder with jobs in it)")


def report_scale(results: Path, asked: str | None) -> str:
    """The scale label a report reads ("none" for jobs run without --scale): the one asked
    for, or the only one in the store."""
    from tscl.job.store import distinct_values

    present = distinct_values(results, "scale")
    shown = ", ".join(present)
    if asked is not None:
        label = asked
        if label not in present:
            raise UsageError(
                f"--scale {asked}: no results at that scale in {results}; it holds: {shown}"
            )
        return label
    if len(present) != 1:
        raise UsageError(
            f"{results} holds results of several scales ({shown}): choose one with --scale"
        )
    return present[0]


def report_version(results: Path, asked: int | None) -> int:
    """The algorithm version a report reads: the one asked for, else this tscl's; a store with
    rows of older versions only is refused with the option that reads it."""
    from tscl import ALGORITHM_VERSION
    from tscl.job.store import distinct_values

    present = distinct_values(results, "algorithm_version")
    shown = ", ".join(map(str, present))
    if asked is not None:
        if asked not in present:
            raise UsageError(
                f"--algorithm-version {asked}: no rows of that version in {results}; "
                f"it holds: {shown}"
            )
        return asked
    if present and ALGORITHM_VERSION not in present:
        raise UsageError(
            f"{results} holds rows of algorithm version {shown} only, and this tscl writes "
            f'version {ALGORITHM_VERSION} (docs/store.md, "Algorithm versions"): read them with '
            f"--algorithm-version {present[-1]}"
        )
    return ALGORITHM_VERSION


def load_selected(file: Path, scale: str | None, only: list[str] | None):
    import warnings

    from tscl.experiments.parser import load_jobs
    from tscl.foundation.errors import DSLWarning
    from tscl.planning.selection import select

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DSLWarning)
        jobs = load_jobs(file, scale)
    selected = select(jobs, only or [])
    chosen = {name for job in selected for name in job.experiments}
    for warning in caught:
        if issubclass(warning.category, DSLWarning):
            # of the experiments this command runs or plans, not of every one in the file
            experiment = getattr(warning.message, "experiment", None)
            if experiment is None or experiment in chosen:
                stderr.print(f"warning: {warning.message}", highlight=False, markup=False)
        else:
            warnings.warn_explicit(
                warning.message, warning.category, warning.filename, warning.lineno
            )
    return selected


def quietly_loaded(file: Path, scale: str | None, version: int | None = None):
    """The file's jobs without its DSLWarnings: a report of the file, or a second reading of it
    within one command, is not the place to repeat what `plan` and `run` say of its budget."""
    import warnings

    from tscl import ALGORITHM_VERSION
    from tscl.experiments.parser import load_jobs
    from tscl.foundation.errors import DSLWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DSLWarning)
        return load_jobs(file, scale, ALGORITHM_VERSION if version is None else version)
