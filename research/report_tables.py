"""Markdown pieces of ``REPRODUCTION.md``: a table of numbers and a figure with its SVG link."""

from __future__ import annotations

from typing import Any


def md_table(head: list[str], rows: list[list[Any]]) -> str:
    """A Markdown table; a float is written with 3 significant digits below 0.01, 2 decimals
    below 100 and 1 above, None and NaN as an en dash."""

    def f(v: Any) -> str:
        if v is None:
            return "–"
        if isinstance(v, float):
            if v != v:
                return "–"
            return (
                f"{v:.3g}"
                if (v != 0 and abs(v) < 0.01)
                else f"{v:.2f}"
                if abs(v) < 100
                else f"{v:.1f}"
            )
        return str(v)

    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(f(v) for v in r) + " |" for r in rows]
    return "\n".join(lines)


def fig(figs_rel: str, name: str, alt: str) -> str:
    """A figure's PNG and a link to its SVG, both under ``figs_rel``."""
    return f"![{alt}]({figs_rel}/{name}.png)  \n[SVG]({figs_rel}/{name}.svg)"
