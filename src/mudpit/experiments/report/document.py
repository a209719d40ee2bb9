"""The report's document: headings, text, tables and figures, written as Markdown and as one
self-contained HTML page; and the number formats its tables print."""

from __future__ import annotations

import base64
import dataclasses
import html
from pathlib import Path

from mudpit.experiments.store.files import save_figure
from mudpit.text import number

FIGURE_DPI = 100
#: The test sets' names in headings.
SET_TITLES = {"interp": "interpolation", "extrap": "extrapolation"}


# ---- the report's blocks -----------------------------------------------------------------------------------


@dataclasses.dataclass
class Document:
    """The report as blocks, rendered once as Markdown and once as self-contained HTML."""

    figures_dir: Path
    blocks: list = dataclasses.field(default_factory=list)

    def heading(self, text: str, level: int = 2):
        self.blocks.append(("heading", level, text))

    def text(self, text: str):
        self.blocks.append(("text", text))

    def link(self, text: str, href: str):
        """A line with a link to a file beside the report (``href`` relative to the report's folder)."""
        self.blocks.append(("link", text, href))

    def table(self, header: list[str], rows: list[list[str]]):
        self.blocks.append(("table", header, rows))

    def figure(self, fig, name: str, caption: str):
        path = save_figure(fig, self.figures_dir / f"{name}.png", dpi=FIGURE_DPI)
        self.blocks.append(("figure", path, caption))

    def markdown(self) -> str:
        parts = []
        for block in self.blocks:
            kind = block[0]
            if kind == "heading":
                parts.append("#" * block[1] + " " + block[2])
            elif kind == "text":
                parts.append(block[1])
            elif kind == "link":
                parts.append(f"[{block[1]}]({block[2]})")
            elif kind == "table":
                header, rows = block[1], block[2]
                lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
                lines += ["| " + " | ".join(row) + " |" for row in rows]
                parts.append("\n".join(lines))
            else:
                parts.append(f"![{block[2]}](figures/{block[1].name})\n\n*{block[2]}*")
        return "\n\n".join(parts) + "\n"

    def html(self, title: str) -> str:
        esc = html.escape
        parts = []
        for block in self.blocks:
            kind = block[0]
            if kind == "heading":
                parts.append(f"<h{block[1]}>{esc(block[2])}</h{block[1]}>")
            elif kind == "text":
                parts.append(f"<p>{esc(block[1])}</p>")
            elif kind == "link":
                parts.append(f'<p><a href="{esc(block[2])}">{esc(block[1])}</a></p>')
            elif kind == "table":
                head = "".join(f"<th>{esc(h)}</th>" for h in block[1])
                body = "".join(
                    "<tr>" + "".join(f"<td>{esc(c)}</td>" for c in row) + "</tr>" for row in block[2]
                )
                parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
            else:
                data = base64.b64encode(block[1].read_bytes()).decode("ascii")
                parts.append(
                    f'<figure><img alt="{esc(block[2])}" src="data:image/png;base64,{data}">'
                    f"<figcaption>{esc(block[2])}</figcaption></figure>"
                )
        style = (
            "body{font-family:sans-serif;max-width:70em;margin:auto;padding:1em}"
            "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:2px 6px;"
            "text-align:right}img{max-width:100%}figcaption{font-style:italic}"
        )
        return (
            f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{esc(title)}</title>'
            f"<style>{style}</style></head><body>\n" + "\n".join(parts) + "\n</body></html>\n"
        )


def new_figure(figsize=(6.4, 3.6)):
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout="constrained")  # panels side by side keep their labels apart


def interval_text(ci: list, scale: float = 1.0, spec: str = ".1f") -> str:
    """A [lo, point, hi] interval as 'point [lo, hi]'; 'point (no CI, one seed)' where the bounds are
    None (a single run has no spread to resample)."""
    lo, point, hi = (None if v is None else scale * v for v in ci)
    if lo is None or hi is None:
        return f"{point:{spec}} (no CI, one seed)"
    return f"{point:{spec}} [{lo:{spec}}, {hi:{spec}}]"


def ci_pct(ci: list) -> str:
    """A [lo, point, hi] interval of a fraction, in %."""
    return interval_text(ci, 100.0)


def pm(stat: dict, spec=".2f") -> str:
    """A mean +- std cell of ``mean_std``; the std is '-' below two values."""
    if stat["mean"] is None:
        return "-"
    return f"{format(stat['mean'], spec)} ± {number(stat['std'], spec)}"
