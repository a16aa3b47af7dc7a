"""The reproduction report, as Markdown and as self-contained HTML (figures
embedded), rendered from one list of blocks."""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass
from typing import Sequence, Union


@dataclass
class Heading:
    text: str
    level: int = 2


@dataclass
class Para:
    text: str


@dataclass
class Table:
    header: Sequence[str]
    rows: Sequence[Sequence[str]]


@dataclass
class Figure:
    path: str  # relative to the report
    png: bytes  # the image's bytes: PNG, or GIF for an animation (by its path's suffix)
    caption: str


@dataclass
class Bullets:
    items: Sequence[str]


Block = Union[Heading, Para, Table, Figure, Bullets]


class Best(str):
    """A table cell holding the best value of its column: bold in both formats."""


def to_markdown(blocks: Sequence[Block]) -> str:
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append("#" * b.level + " " + b.text)
        elif isinstance(b, Para):
            out.append(b.text)
        elif isinstance(b, Bullets):
            out.append("\n".join(f"- {i}" for i in b.items))
        elif isinstance(b, Table):
            esc = lambda s: (f"**{s}**" if isinstance(s, Best) else str(s)).replace("|", "\\|")  # noqa: E731
            lines = ["| " + " | ".join(esc(h) for h in b.header) + " |", "|" + "---|" * len(b.header)]
            lines += ["| " + " | ".join(esc(c) for c in r) + " |" for r in b.rows]
            out.append("\n".join(lines))
        elif isinstance(b, Figure):
            out.append(f"![{b.caption}]({b.path})\n\n*{b.caption}*")
        out.append("")
    return "\n".join(out)


# A word longer than the line (a study's path in its title) breaks rather than widening the page (overflow-wrap).
_CSS = """body{font-family:system-ui,-apple-system,Segoe UI,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45;overflow-wrap:break-word}
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}.wide{overflow-x:auto;max-width:100%}th,td{border:1px solid #ccc;padding:4px 8px;text-align:left;vertical-align:top}
th{background:#f3f3f3}img{max-width:100%;border:1px solid #ddd}figure{margin:1.5em 0}figcaption{font-style:italic;color:#555}
.held{color:#0a7d28;font-weight:600}.best{font-weight:700;background:#e8f5e9}.not{color:#b3261e;font-weight:600}.na{color:#777;font-weight:600}code{background:#f5f5f5;padding:0 3px}"""


def _cell(c: str) -> str:
    cls = "best" if isinstance(c, Best) else {"held": "held", "not held": "not", "not tested": "na", "FAILED": "not",
                                              "failed": "not"}.get(str(c))
    s = html.escape(str(c))
    return f'<td class="{cls}">{s}</td>' if cls else f"<td>{s}</td>"


def to_html(blocks: Sequence[Block], title: str) -> str:
    out = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title><style>{_CSS}</style></head><body>"]
    for b in blocks:
        if isinstance(b, Heading):
            out.append(f"<h{b.level}>{html.escape(b.text)}</h{b.level}>")
        elif isinstance(b, Para):
            out.append(f"<p>{_inline(b.text)}</p>")
        elif isinstance(b, Bullets):
            out.append("<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in b.items) + "</ul>")
        elif isinstance(b, Table):
            head = "".join(f"<th>{html.escape(str(h))}</th>" for h in b.header)
            body = "".join("<tr>" + "".join(_cell(c) for c in r) + "</tr>" for r in b.rows)
            out.append(f"<div class='wide'><table><tr>{head}</tr>{body}</table></div>")  # a wide table scrolls in its box
        elif isinstance(b, Figure):
            data = base64.b64encode(b.png).decode("ascii")
            mime = "image/gif" if b.path.endswith(".gif") else "image/png"
            out.append(f"<figure><img alt='{html.escape(b.caption)}' src='data:{mime};base64,{data}'>"
                       f"<figcaption>{html.escape(b.caption)}</figcaption></figure>")
    out.append("</body></html>")
    return "\n".join(out)


_LINK = re.compile(r"\[([^\]]+)\]\(([^()\s]+)\)")


def _inline(text: str) -> str:
    """Markdown `code` spans to <code> and [text](relative/link) to <a>; everything else escaped."""
    parts = html.escape(text).split("`")
    return "".join(f"<code>{p}</code>" if k % 2 else _LINK.sub(r"<a href='\2'>\1</a>", p) for k, p in enumerate(parts))
