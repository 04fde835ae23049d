"""User-facing errors: one clear line, exit code 2 from the CLI (3 for a results folder that
cannot be written)."""

from __future__ import annotations

import difflib
import errno
import os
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


class ConfigError(ValueError):
    """A value a spec or a config refuses (tscl/rl/config.py, tscl/experiments/spec.py), with
    the key that set it (a field, dotted below the spec: "teacher_ppo.network"), which the
    parser turns into file:line:key."""

    def __init__(self, key: str, message: str):
        super().__init__(message)
        self.key = key


def check_range(config: object, keys: Iterable[str], low: float, high: float | None = None) -> None:
    """Each of `keys` of `config` in [low, high] (no upper bound for None), else a ConfigError
    at the first one outside, saying what was expected as the parser always has."""
    if high is not None:
        expected = f"a number in [{low:g}, {high:g}]"
    else:
        expected = "a positive integer" if low == 1 else f"an integer >= {low:g}"
    for key in keys:
        value = getattr(config, key)
        if value < low or (high is not None and value > high):
            raise ConfigError(key, f"expected {expected}, found {value}")


class DSLWarning(UserWarning):
    """Something in experiments.toml that is valid but likely not meant (a value given twice in
    an axis), located as a DSLError is; `tscl` prints it as "warning: FILE:LINE: KEY: ...",
    for the experiments a command selected (`experiment`: the one it is about, if any)."""

    def __init__(self, message: str, experiment: str | None = None):
        super().__init__(message)
        self.experiment = experiment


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


# The errors a results folder gives when it cannot take a write: a full disk or quota, a
# read-only filesystem, no permission. Any other OSError stays a job's own failure.
UNWRITABLE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM})
# The CLI's exit code when the results folder cannot be written (docs/store.md, "A sick disk").
UNWRITABLE_EXIT = 3


class StoreUnwritable(Exception):  # noqa: N818  (the disk's condition, not tscl's error)
    """The results folder refused a write. Nothing finished is lost and the job that hit it is
    resumable from its last checkpoint once the disk is fixed; the CLI prints one line and exits
    with UNWRITABLE_EXIT."""

    def __init__(self, path: str, reason: str):
        self.path, self.reason = path, reason
        super().__init__(f"cannot write {path}: {reason}")

    def __reduce__(self):  # crosses process boundaries (a local worker's pipe, a Ray task)
        return (StoreUnwritable, (self.path, self.reason))

    @classmethod
    def from_os_error(cls, error: OSError, where: str | Path) -> StoreUnwritable:
        """`error` as raised by a write under `where` (its own path when it names one)."""
        reason = f"[Errno {error.errno}] {error.strerror or os.strerror(error.errno or 0)}"
        return cls(str(error.filename or where), reason)


class StoreLost(Exception):  # noqa: N818  (a condition, not a bug)
    """The job is no longer this process's to write: another process took it over (on object
    storage, after this one stalled past its lease). It stops without recording anything; the
    other process carries it on to the same rows."""


def is_unwritable(error: BaseException) -> bool:
    return isinstance(error, OSError) and error.errno in UNWRITABLE_ERRNOS
