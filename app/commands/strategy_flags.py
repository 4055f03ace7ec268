"""Command-line flags for the strategy options, generated from the strategy registry.

Every public option of every registered strategy (:func:`simcore.strategies.option_fields`)
becomes one flag, ``--kp``, ``--horizon-s``, ``--soc-points`` ...; its help says which
strategies take it and their defaults; a value is passed only to the strategies that take it,
and only when given, so each strategy's own defaults hold. Bounds are checked by the
strategy's options model (one place), which names the option in its error.

The registry imports numba; the flags are therefore added when the sub-command is parsed or
its help is shown (:func:`add_lazily`), so ``phev-planner --help`` stays fast.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from collections.abc import Sequence

Adder = Callable[[argparse.ArgumentParser], None]


class _LazyFlags:
    """Mixed into a parser's own class: runs its pending flag adders before parsing or help.

    A mixin, not a parser class of its own: :func:`add_lazily` puts it in front of whatever
    class the parser already has (``app.cli.Parser``, which reads ``--from -33.9,18.4`` as a
    value), so that class's behaviour is kept (issue #26 item 5).
    """

    _pending: list[Adder]

    def _materialise(self) -> None:
        pending = self.__dict__.pop("_pending", [])
        for add in pending:
            add(self)

    def parse_known_args(
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        self._materialise()
        return super().parse_known_args(args, namespace)  # type: ignore[misc]  # a mixin

    def format_help(self) -> str:
        self._materialise()
        return super().format_help()  # type: ignore[misc]

    def format_usage(self) -> str:
        self._materialise()
        return super().format_usage()  # type: ignore[misc]


_LAZY_CLASSES: dict[type, type] = {}


def _lazy_class(cls: type) -> type:
    """``cls`` with :class:`_LazyFlags` in front (one class per parser class)."""
    if issubclass(cls, _LazyFlags):
        return cls
    if cls not in _LAZY_CLASSES:
        _LAZY_CLASSES[cls] = type(f"Lazy{cls.__name__}", (_LazyFlags, cls), {})
    return _LAZY_CLASSES[cls]


def add_lazily(parser: argparse.ArgumentParser, add: Adder) -> None:
    """Run ``add(parser)`` the first time ``parser`` parses or formats its help.

    The parser keeps its class's behaviour (its class gains the :class:`_LazyFlags` mixin).
    """
    parser.__class__ = _lazy_class(type(parser))
    parser.__dict__.setdefault("_pending", []).append(add)


def flag_name(option: str) -> str:
    return "--" + option.replace("_", "-")


def add_strategy_flags(parser: argparse.ArgumentParser, exclude: Iterable[str] = ()) -> None:
    """One flag per strategy option (default None: not given), except ``exclude``."""
    from simcore.strategies import option_fields
    from simcore.strategies.base import choices

    skip = set(exclude)
    group = parser.add_argument_group(
        "strategy options (each passed to the strategies that take it)"
    )
    for name, f in option_fields().items():
        if name in skip:
            continue
        if f.type is bool:
            group.add_argument(
                flag_name(name),
                dest=name,
                default=None,
                action=argparse.BooleanOptionalAction,
                help=f.help(),
            )
        elif choices(f.field.annotation):
            group.add_argument(
                flag_name(name),
                dest=name,
                default=None,
                choices=choices(f.field.annotation),
                help=f.help(),
            )
        else:
            group.add_argument(
                flag_name(name),
                dest=name,
                default=None,
                type=f.type,
                metavar=f.type.__name__.upper(),
                help=f.help(),
            )


def list_strategy_names(parser: argparse.ArgumentParser, dest: str) -> None:
    """Append the registered strategies, each with its one-line summary, to the help of the
    option stored in ``dest`` (``--strategies``, ``--strategy``)."""
    import re

    from simcore.strategies import strategy_catalogue

    def short(summary: str) -> str:  # "A-ECMS: the equivalence ... (thesis 4.3)." -> "A-ECMS, 4.3"
        name = re.split(r":| with ", summary)[0].strip().rstrip(".")
        section = re.search(r"thesis (\d[\d.]*\d)", summary)
        return f"{name}, thesis {section.group(1)}" if section else name

    action = next(a for a in parser._actions if a.dest == dest)
    names = ", ".join(f"{s['name']} ({short(s['summary'])})" for s in strategy_catalogue())
    given = action.default and "default" not in (action.help or "")
    default = f" (default {action.default})" if given else ""
    action.help = f"{action.help}{default}; the strategies: {names}"


def strategy_options(args: argparse.Namespace, exclude: Iterable[str] = ()) -> dict[str, Any]:
    """The strategy options given on the command line (flat: option name -> value)."""
    from simcore.strategies import option_fields

    skip = set(exclude)
    return {
        name: getattr(args, name)
        for name in option_fields()
        if name not in skip and getattr(args, name, None) is not None
    }


def parse_scalar(text: str, typ: type) -> Any:
    """One comma-list item as ``typ`` (``bool`` from true/false/yes/no/1/0)."""
    if typ is bool:
        low = text.strip().lower()
        if low in ("true", "yes", "1", "on"):
            return True
        if low in ("false", "no", "0", "off"):
            return False
        raise ValueError(text)
    return typ(text.strip())


def add_co2_basis_flags(parser: argparse.ArgumentParser) -> None:
    """``--co2-basis`` and ``--charger-efficiency`` (:mod:`simcore.co2`)."""
    parser.add_argument(
        "--co2-basis",
        choices=("battery", "wall"),
        default="battery",
        help="what the grid CO2 prices: the battery energy spent (battery, default: the "
        "thesis's definition, section 3.3) or the wall energy through the charger (wall)",
    )
    parser.add_argument(
        "--charger-efficiency",
        type=float,
        default=None,
        help="charger efficiency of the wall basis (default the vehicle's: 0.86, FASTSim)",
    )
