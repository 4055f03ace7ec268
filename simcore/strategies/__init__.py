"""Power-split strategies behind one interface (:mod:`simcore.strategies.base`).

Importing this package registers every bundled strategy by name, each with its options
model; the edges (CLI, HTTP, sweeps) read the options from here.
"""

from simcore.strategies import ev_cs, ecms, aecms, preview, dp  # noqa: F401, I001  (registers, in this order)
from simcore.strategies.base import (
    OptionField,
    Strategy,
    StrategyOptions,
    StrategySpec,
    UnknownStrategyError,
    get_strategy,
    list_strategies,
    option_fields,
    options_taken,
    parse_options,
    select_options,
    strategy_catalogue,
    strategy_spec,
)

__all__ = [
    "OptionField",
    "Strategy",
    "StrategyOptions",
    "StrategySpec",
    "UnknownStrategyError",
    "get_strategy",
    "list_strategies",
    "option_fields",
    "options_taken",
    "parse_options",
    "select_options",
    "strategy_catalogue",
    "strategy_spec",
]
