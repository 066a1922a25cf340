"""One table formatter for every printed and written table: rows of cells rendered as
Markdown or LaTeX (booktabs), with LaTeX's special characters escaped in one place."""

from __future__ import annotations

from typing import Callable, Sequence

Column = tuple[str, str, "str | Callable[[object], str]"]
"""(header, key of the row dict, format spec like '.1f' or a function of the value)."""

PERCENT = lambda v: f"{100 * v:.0f} %"  # noqa: E731  (a rate in [0, 1] as a whole percentage)

_TEX = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_", "{": r"\{",
        "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}", "±": r"$\pm$"}


def tex_escape(text: str) -> str:
    """``text`` with LaTeX's special characters escaped (and ± as $\\pm$)."""
    return "".join(_TEX.get(ch, ch) for ch in str(text))


def cell(value, fmt: str | Callable[[object], str] = "") -> str:
    return fmt(value) if callable(fmt) else format(value, fmt)


def render(header: Sequence[str], body: Sequence[Sequence[str]], kind: str = "md") -> list[str]:
    """The lines of a table of string cells as Markdown ('md') or a LaTeX tabular ('tex')."""
    if kind == "md":
        return (["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
                + ["| " + " | ".join(row) + " |" for row in body])
    if kind == "tex":
        return (["\\begin{tabular}{l" + "c" * (len(header) - 1) + "}", "\\toprule",
                 " & ".join(tex_escape(h) for h in header) + " \\\\", "\\midrule"]
                + [" & ".join(tex_escape(c) for c in row) + " \\\\" for row in body]
                + ["\\bottomrule", "\\end{tabular}"])
    raise ValueError(f"unknown table kind {kind!r}; known: 'md', 'tex'")


def format_table(rows: Sequence[dict], columns: Sequence[Column], kind: str = "md") -> str:
    """``rows`` (dicts) as a table with one column per (header, key, format)."""
    body = [[cell(r[key], fmt) for _, key, fmt in columns] for r in rows]
    return "\n".join(render([h for h, _, _ in columns], body, kind))
