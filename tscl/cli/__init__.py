"""The `tscl` command line: thin Typer commands over the library, one module per command
(`tscl.cli.common` holds the app and what they share). Data goes to stdout, logs and progress to
stderr; bad input exits with code 2 (full traceback with --debug)."""

# Each module registers its command on the app, in the order `tscl --help` lists them.
from tscl.cli import run_command, plan_command, query_command, report_command  # noqa: F401, I001
from tscl.cli import prune_command, tasks_command  # noqa: F401
from tscl.cli.common import app

__all__ = ["app"]
