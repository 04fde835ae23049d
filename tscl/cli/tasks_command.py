"""`tscl tasks`: the tasks of a suite or of an experiment, with their limits."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from tscl.cli.common import (
    ExperimentsFileOpt,
    app,
    fail,
    load_selected,
    stderr,
    stdout,
)
from tscl.foundation.errors import UsageError
from tscl.foundation.terminal import print_table, reader_may_stop


@app.command()
def tasks(
    suite: Annotated[
        str | None,
        typer.Argument(
            metavar="SUITE",
            help='minigrid (the default), football, or a suite of your own ("package.module:Class").',
            show_default=False,
        ),
    ] = None,
    experiment: Annotated[
        str | None,
        typer.Option(
            "--experiment",
            "-x",
            metavar="NAME",
            help="The tasks of this experiment's suite instead (a gymnasium suite's "
            "tasks are an experiment's own), with their environment ids and arguments.",
        ),
    ] = None,
    experiments: ExperimentsFileOpt = Path("experiments.toml"),
    scale: Annotated[
        str | None,
        typer.Option(
            "--scale", "-s", metavar="NAME", help="The scale the experiment's jobs are read at."
        ),
    ] = None,
) -> None:
    """List the tasks of a suite with their episode limits, and its observations and actions
    (on stderr).

    \b
    Examples:
      tscl tasks
      tscl tasks football
      PYTHONPATH=examples tscl tasks corridor_suite:CorridorSuite
      tscl tasks --experiment gymnasium-doorkey-sizes --experiments experiments.toml
    """
    from tscl.envs import get_suite
    from tscl.envs.suite import takes_tasks_from_experiment

    try:
        if experiment is not None:
            if suite is not None:
                raise UsageError("give a SUITE or --experiment, not both")
            found, definitions = _experiment_suite(experiments, experiment, scale)
        elif takes_tasks_from_experiment(suite or "minigrid"):
            raise UsageError(
                f"suite {suite!r} takes its tasks from an experiment: tscl tasks --experiment "
                "NAME --experiments FILE lists an experiment's"
            )
        else:
            found, definitions = get_suite(suite or "minigrid"), {}
    except ValueError as error:
        raise fail(UsageError(str(error))) from None
    except UsageError as error:
        raise fail(error) from None
    rows = [(t, found.max_steps(t)) for t in found.tasks]
    if definitions:
        columns = ["task", "max_steps", "id", "kwargs"]
        rows = [
            (t, limit, definitions[t].env_id, json.dumps(definitions[t].kwargs_dict()))
            for t, limit in rows
        ]
    else:
        columns = ["task", "max_steps"]
    with reader_may_stop():
        print_table(columns, rows, stdout, whole=["task", "id"])
    stderr.print(_shapes_line(found), highlight=False)


def _shapes_line(found) -> str:
    """The suite's task count, observations and actions, in words."""
    import numpy

    dtype = numpy.dtype(found.obs_dtype).name  # get_suite completes a plugin's defaults
    if found.frame_shape:  # an image followed by a vector (football's frames, previous action)
        shape = "x".join(map(str, found.frame_shape))
        observed = f"{shape} {dtype} frames and {found.extra_inputs} more inputs"
    else:
        observed = f"{'x'.join(map(str, found.obs_shape))} {dtype}"
    return f"{len(found.tasks)} tasks; observations {observed}, {found.num_actions} actions"


def _experiment_suite(file: Path, name: str, scale: str | None) -> tuple:
    """The suite of experiment `name`'s jobs (a UsageError if they run several) and its task
    definitions by name ({} for a suite with tasks of its own)."""
    from tscl.experiments.spec import resolve
    from tscl.reports.experiment import experiment_jobs

    jobs = experiment_jobs(load_selected(file, scale, None), name)
    suites = sorted({j.spec.suite for j in jobs})
    if len(suites) > 1:
        raise UsageError(
            f"--experiment {name!r} runs several suites ({', '.join(suites)}): name one"
        )
    spec = jobs[0].spec
    return resolve(spec).suite, {d.name: d for d in spec.task_definitions}
