"""Classes named in experiment files (teachers and suites of one's own): found by an installed
package's entry point or as "package.module:ClassName", imported with errors that say what to
do."""

from __future__ import annotations

import importlib


class PluginError(ValueError):
    """A plugin that cannot be used as declared: its import, methods, parameters or version.
    `key`: the file's key at fault, where there is one."""

    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.key = key


def installed_plugins(group: str) -> dict[str, str]:
    """Entry points of installed packages in `group` (e.g. tscl.teachers): {name: "module:Class"}."""
    from importlib.metadata import entry_points  # 50 ms: only where a name is not built in

    return {ep.name: ep.value for ep in entry_points(group=group)}


def import_class(kind: str, name: str, path: str) -> type:
    """The class at `path` ("module:Class") of the `kind` plugin called `name` in the file."""
    module, _, attribute = path.partition(":")
    try:
        found = getattr(importlib.import_module(module), attribute)
    except ImportError as error:
        hint = ""
        if isinstance(error, ModuleNotFoundError) and module.startswith(error.name or "\0"):
            # the plugin's own module (not one it imports) is not on the path
            hint = (
                "; a plugin's module must be importable where tscl runs: put its folder on "
                "PYTHONPATH (e.g. `PYTHONPATH=. tscl run ...`) or install its package"
            )
        raise PluginError(f"{kind} {name!r}: cannot import {module!r}: {error}{hint}") from None
    except AttributeError:
        raise PluginError(f"{kind} {name!r}: module {module!r} has no {attribute!r}") from None
    if not isinstance(found, type):
        raise PluginError(f"{kind} {name!r}: {attribute!r} is not a class")
    return found


def check_methods(kind: str, name: str, cls: type, methods: tuple[str, ...], docs: str) -> None:
    """A PluginError naming the protocol's methods `cls` lacks (`docs`: where it is written)."""
    if missing := [m for m in methods if not callable(getattr(cls, m, None))]:
        raise PluginError(
            f"{kind} {name!r} lacks the {kind} protocol's {', '.join(missing)} ({docs})"
        )


def declared_version(kind: str, name: str, cls: type, changes: str) -> str:
    """The plugin class's `version` as text (part of its jobs' ids); a PluginError where it
    declares none. `changes`: what a new version marks (e.g. "its choices change")."""
    version = getattr(cls, "version", None)
    if not isinstance(version, str | int) or isinstance(version, bool) or version == "":
        raise PluginError(
            f'{kind} {name!r} declares no version: give the class `version = "1"` and change it '
            f"whenever {changes}, so results of different versions never mix"
        )
    return str(version)
