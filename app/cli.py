"""The ``phev-planner`` command line.

Each sub-command lives in its own module under :mod:`app.commands` and exposes
``register(subparsers)``; heavy libraries (numba, rasterio, networkx, FastAPI) are imported
inside the commands so that ``phev-planner --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
from typing import Any, NoReturn

#: A number, or comma-separated numbers, that may begin with a minus sign: a ``LAT,LON``
#: pair (``-33.9,18.4``) or a sweep axis (``--soc-init -0.1,0.5``). No option starts with a
#: digit, so such a word is always a value.
_NUMBER = r"-?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?"
_COORDINATE = re.compile(rf"^\s*{_NUMBER}(\s*,\s*{_NUMBER})*\s*$")


class Parser(argparse.ArgumentParser):
    """argparse that reads ``--from -33.9,18.4`` like ``--from=-33.9,18.4``.

    Plain argparse takes any word starting with ``-`` for an option unless it is a bare
    negative number; a coordinate pair (or a list of numbers) is never an option, so it is
    read as a value. Sub-command parsers inherit the class, and keep it when their strategy
    flags are added lazily (:func:`app.commands.strategy_flags.add_lazily`).
    """

    def _parse_optional(self, arg_string: str) -> Any:  # argparse's private tuple
        if _COORDINATE.match(arg_string):
            return None
        return super()._parse_optional(arg_string)

    def error(self, message: str) -> NoReturn:
        """One line that says what is wrong, and where the options are (not the whole usage:
        ``plan``'s is 26 lines, issue #26 item 6); exit code 2 as argparse's."""
        self.exit(2, f"{self.prog}: error: {message}\n(options: {self.prog} --help)\n")


class _VersionAction(argparse.Action):
    """``--version``, reading the installed version only when asked (importlib.metadata and
    the distribution lookup cost a cold ``route`` about a tenth of its time, issue #28)."""

    def __init__(
        self,
        option_strings: list[str],
        dest: str = argparse.SUPPRESS,
        default: Any = argparse.SUPPRESS,
        help: str | None = None,
    ) -> None:
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> NoReturn:
        print(_version())  # on stdout, as argparse's own version action
        parser.exit()


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"phev-planner {version('phev-planner')}"
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "phev-planner (not installed: version unknown)"


# Order here is the order in --help.
COMMAND_MODULES = [
    "simulate",
    "cycles",
    "route",
    "elevation",
    "plan",
    "vehicles",
    "regions",
    "places",
    "replan",
    "evaluate",
    "reproduce",
    "sweep",
    "batch",
    "serve",
]


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser; given ``argv`` naming a command, only that command's module is imported
    (a cold ``route`` must not import every command's dependencies, issue #13)."""
    names = COMMAND_MODULES
    if argv:
        first = next((a for a in argv if not a.startswith("-")), None)
        if first in COMMAND_MODULES and "-h" not in argv[:1] and "--help" not in argv[:1]:
            names = [first]
    parser = Parser(
        prog="phev-planner",
        description="Plan how a plug-in hybrid spends its battery on a trip (route, grade, "
        "velocity, power split, CO2).",
    )
    parser.add_argument(
        "--version", action=_VersionAction, help="show program's version number and exit"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in names:
        module = importlib.import_module(f"app.commands.{name}")
        module.register(sub)
    return parser


def configure_catalogue() -> None:
    """Point the catalogue at the user's regions folder (``PHEV_REGIONS_DIR``) and the store's
    vehicles (``PHEV_STORE_PATH``), as the server does."""
    from app.paths import catalogue_paths
    from app.services.user_vehicles import configure_process

    store_file, regions_folder = catalogue_paths()  # as Settings() would, without pydantic
    configure_process(store_file, regions_folder)
    # processes a command starts (sweep's Dask workers) find the same regions folder
    os.environ.setdefault("PHEV_REGIONS_DIR", str(regions_folder))


def main(argv: list[str] | None = None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        configure_catalogue()
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except (
        Exception
    ) as exc:  # a user's error becomes one readable line and exit code 2; a bug, a traceback
        from app.errors import MissingExtraError, is_user_error, user_message

        if is_user_error(exc, "cli") or isinstance(exc, MissingExtraError):
            print(f"error: {user_message(exc, 'cli')}", file=sys.stderr)
            return 2
        raise


if __name__ == "__main__":
    sys.exit(main())
