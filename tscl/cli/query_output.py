"""`tscl query`'s csv and json output, written from DuckDB's rows as they are fetched (no
dataframe library: a query's answer streams to stdout in chunks, so `| head` stops it early and
a large answer never sits in memory twice).

CSV has no lists or structs: such values are written as JSON text (`[0.5, 0.25]`). JSON is one
array of row objects; NaN and infinities, which JSON cannot spell, become null.
"""

from __future__ import annotations

import csv
import datetime
import decimal
import json
import math
from collections.abc import Iterable, Iterator, Sequence
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    import duckdb

Row = Sequence[object]

CHUNK_ROWS = 10_000


def fetched_rows(answer: duckdb.DuckDBPyConnection) -> Iterator[tuple]:
    """The rows of an executed DuckDB statement, fetched CHUNK_ROWS at a time."""
    while chunk := answer.fetchmany(CHUNK_ROWS):
        yield from chunk


def write_csv(columns: Sequence[str], rows: Iterable[Row], out: TextIO) -> None:
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([csv_cell(value) for value in row])


def write_json(columns: Sequence[str], rows: Iterable[Row], out: TextIO) -> None:
    out.write("[")
    for index, row in enumerate(rows):
        record = {name: json_value(value) for name, value in zip(columns, row, strict=True)}
        out.write(("," if index else "") + json.dumps(record, default=str, allow_nan=False))
    out.write("]\n")


def csv_cell(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return _float_text(value)
    if isinstance(value, list | tuple | dict):
        return json.dumps(json_value(value), default=str, allow_nan=False)
    if isinstance(value, datetime.datetime | datetime.date):
        return value.isoformat()
    return str(value)


def json_value(value: object) -> object:
    """`value` with its non-finite floats (at any depth) as None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, decimal.Decimal):  # DuckDB's type of literals such as 1.5
        return float(value)
    if isinstance(value, list | tuple):
        return [json_value(item) for item in value]
    if isinstance(value, dict):
        return {str(key): json_value(item) for key, item in value.items()}
    if isinstance(value, datetime.datetime | datetime.date):
        return value.isoformat()
    return value


def _float_text(value: float) -> str:
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return repr(value)
