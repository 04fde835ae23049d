"""`tscl query`: DuckDB SQL over the store."""

from __future__ import annotations

import sys
from enum import StrEnum
from typing import Annotated

import typer

from tscl.cli.common import (
    ResultsOpt,
    app,
    fail,
    require_store,
    stdout,
)
from tscl.foundation.errors import UsageError
from tscl.foundation.terminal import print_table, reader_may_stop


class TableFormat(StrEnum):
    table = "table"
    csv = "csv"
    json = "json"


@app.command()
def query(
    sql: Annotated[
        str,
        typer.Argument(
            metavar="SQL", help="DuckDB SQL over the tables jobs, steps, evals, train, final."
        ),
    ],
    results: ResultsOpt = "results",
    format: Annotated[
        TableFormat, typer.Option("--format", "-f", help="table, csv or json.")
    ] = TableFormat.table,
) -> None:
    """Run DuckDB SQL over the result store (tables: docs/store.md).

    In a pipe the table is tab-separated; --format csv writes list columns as JSON text.

    \b
    Examples:
      tscl query "SELECT task, max(mean_return) FROM evals GROUP BY task"
      tscl query "SELECT job_id, status, steps_done FROM jobs WHERE status <> 'done'"
      tscl query "SELECT * FROM evals WHERE task = 'Empty-5x5'" --format csv > evals.csv
    """
    import duckdb

    from tscl.cli.query_output import fetched_rows, write_csv, write_json
    from tscl.job.store import connect
    from tscl.remote.location import as_results, readable

    try:
        folder = readable(as_results(results))
        require_store(folder)
        answer = connect(folder).execute(sql)
        if answer.description is None:
            return
        columns = [described[0] for described in answer.description]
        rows = fetched_rows(answer)
        with reader_may_stop():
            if format == TableFormat.csv:
                write_csv(columns, rows, sys.stdout)
            elif format == TableFormat.json:
                write_json(columns, rows, sys.stdout)
            else:
                cells = [[_cell(v) for v in row] for row in rows]
                print_table(columns, cells, stdout, whole=_id_columns(columns),
                            lists=_list_columns(columns, cells))  # fmt: skip
    except duckdb.Error as error:
        raise fail(UsageError(f"query failed: {error}")) from None
    except UsageError as error:
        raise fail(error) from None


def _id_columns(columns: list[str]) -> list[str]:
    """A query's id columns (job_id, ...): never broken on a terminal, so they can be copied."""
    return [c for c in columns if c == "id" or c.endswith("_id")]


def _list_columns(columns: list[str], cells: list[list[str]]) -> list[str]:
    """A query's columns of comma-separated names (the jobs' `experiments`): a terminal breaks
    them after a comma, not inside a name such as first-result."""
    return [
        name for i, name in enumerate(columns)
        if any("," in row[i] for row in cells) and not any(", " in row[i] for row in cells)
    ]  # fmt: skip


def _cell(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return "NULL" if value is None else str(value)
