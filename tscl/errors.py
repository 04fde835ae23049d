"""User-facing errors: one clear line, exit code 2 from the CLI."""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from pathlib import Path


class UsageError(Exception):
    """Bad input from the user (a file, an option). The CLI prints it and exits with code 2."""


class DSLError(UsageError):
    """An error in experiments.toml, located by file, line and key path."""

    def __init__(self, path: Path | str, line: int | None, key: str | None, message: str):
        self.path, self.line, self.key, self.message = Path(path), line, key, message
        location = f"{self.path}:{line}" if line else f"{self.path}"
        super().__init__(f"{location}: {key}: {message}" if key else f"{location}: {message}")


class DSLWarning(UserWarning):
    """Something in experiments.toml that is valid but likely not meant (a value given twice in
    an axis), located as a DSLError is; `tscl` prints it as "warning: FILE:LINE: KEY: ..."."""


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """' (did you mean 'X'?)' for the nearest of `choices`, case aside: those that contain the
    word (`steps`: 'teacher_steps' or 'student_steps'), else the closest spelling; or ''."""
    by_fold = {c.casefold(): c for c in choices}
    folded = word.casefold()
    close = difflib.get_close_matches(folded, list(by_fold), n=1, cutoff=0.8)  # a typo
    if not close and len(folded) > 3:  # a part of the name
        close = [c for c in by_fold if folded in c][:2]
    close = close or difflib.get_close_matches(folded, list(by_fold), n=1, cutoff=0.6)
    return f" (did you mean {' or '.join(repr(by_fold[c]) for c in close)}?)" if close else ""
