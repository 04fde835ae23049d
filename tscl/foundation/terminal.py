"""Tables on stdout: aligned for a person at a terminal, plain for a pipe.

On a terminal a table is drawn by Rich with every column folding rather than truncating (an id
or a name a user must type is never cut to "gridworld-transfer-ba…"); in a pipe or a file it is
tab-separated lines, one per row, headers first, never wrapped, for `cut`, `awk` and spreadsheets.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager

from rich.console import Console
from rich.table import Table


@contextmanager
def reader_may_stop() -> Iterator[None]:
    """Around what a command writes to stdout: a reader that closes the pipe early (`tscl query
    ... | head -1`) ends the command normally, exit 0 and nothing on stderr, as it asked for no
    more. (Click would exit 1.)"""
    try:
        yield
        sys.stdout.flush()
    except BrokenPipeError:
        # Python flushes stdout again at exit and would report the pipe: point it at /dev/null
        # (the recipe of the `signal` module's documentation)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        raise SystemExit(0) from None


def print_table(
    columns: Sequence[str],
    rows: Iterable[Sequence[object]],
    console: Console | None = None,
    whole: Sequence[str] = (),
    lists: Sequence[str] = (),
) -> None:
    """`whole`: columns never broken across lines (ids to copy); the others fold. `lists`:
    columns of comma-separated names, which a terminal breaks after a comma, not inside a
    name (a pipe gets them as they are, for `cut`)."""
    console = console or Console(soft_wrap=True)
    rows = [[_plain(v) for v in row] for row in rows]
    if not console.is_terminal:
        out = console.file if console.file is not None else sys.stdout
        for line in (columns, *rows):
            out.write("\t".join(line) + "\n")
        out.flush()
        return
    table = Table(box=None, header_style="bold", collapse_padding=True, pad_edge=False)
    for index, name in enumerate(columns):
        if name in whole:
            width = max([len(name), *(len(row[index]) for row in rows)])
            table.add_column(name, no_wrap=True, min_width=width)
        elif name in lists:  # as wide as its longest name, broken after a comma
            width = max([len(name), *(len(n) + 1 for row in rows for n in row[index].split(","))])
            table.add_column(name, overflow="fold", min_width=width)
            for row in rows:
                row[index] = row[index].replace(",", ", ")
        else:
            table.add_column(name, overflow="fold")
    for row in rows:
        table.add_row(*row)
    console.print(table, highlight=False, soft_wrap=False)


def _plain(value: object) -> str:
    # a tab or a newline inside a value would break the row apart
    return str(value).replace("\t", " ").replace("\n", " ")
