"""User-facing errors: one clear line, exit code 2 from the CLI."""

from __future__ import annotations

from pathlib import Path


class UsageError(Exception):
    """Bad input from the user (a file, an option). The CLI prints it and exits with code 2."""


class DSLError(UsageError):
    """An error in experiments.toml, located by file, line and key path."""

    def __init__(self, path: Path | str, line: int | None, key: str | None, message: str):
        self.path, self.line, self.key, self.message = Path(path), line, key, message
        location = f"{self.path}:{line}" if line else f"{self.path}"
        super().__init__(f"{location}: {key}: {message}" if key else f"{location}: {message}")
