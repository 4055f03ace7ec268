"""The one interface every power-split strategy implements, and the registry by name."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

from simcore.errors import InvalidOptionError, UnknownStrategyError

if TYPE_CHECKING:
    from simcore.simulate import StrategyResult, TripProblem


class Strategy(Protocol):
    """A power split: chooses one control per step of a :class:`TripProblem`.

    ``solve`` returns a :class:`StrategyResult` built by :func:`simcore.simulate.replay`, so
    every strategy's result has the same shapes and the same physics.
    """

    name: str

    def solve(self, problem: TripProblem, *, started: float | None = None) -> StrategyResult: ...

    def options(self) -> dict[str, Any]: ...


_REGISTRY: dict[str, Callable[..., Strategy]] = {}


def register(name: str) -> Callable[[Callable[..., Strategy]], Callable[..., Strategy]]:
    def deco(factory: Callable[..., Strategy]) -> Callable[..., Strategy]:
        _REGISTRY[name] = factory
        return factory

    return deco


def list_strategies() -> list[str]:
    return list(_REGISTRY)


def get_strategy(name: str, **options: Any) -> Strategy:
    """Build a registered strategy with its options; unknown names and options fail clearly."""
    try:
        factory = _REGISTRY[name]
    except KeyError:
        raise UnknownStrategyError(
            f"unknown strategy {name!r}; choose one of: {', '.join(_REGISTRY)}"
        ) from None
    try:
        return factory(**options)
    except TypeError as exc:  # an option the strategy does not take
        raise InvalidOptionError(f"strategy {name!r}: {exc}") from None
