"""One self-contained HTML page of results: sections of facts, tables and figures (the pictures
embedded as data URIs, so the page is one file that opens anywhere and requests nothing), laid
out to read on a phone as on a laptop."""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass, field
from pathlib import Path

from .io.files import atomic

STYLE = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;line-height:1.45;
  max-width:60rem;margin:0 auto;padding:1rem;color:#222}
h1{font-size:1.6rem}h2{font-size:1.25rem;margin-top:2rem;border-bottom:1px solid #ddd}
p.meaning{background:#f3f6fa;border-left:4px solid #4a78b0;padding:.5rem .8rem}
table{border-collapse:collapse;margin:.6rem 0;display:block;overflow-x:auto}
th,td{text-align:left;vertical-align:top;padding:.25rem .7rem;border-bottom:1px solid #eee}
thead th{border-bottom:2px solid #999}
figure{margin:1rem 0}img{max-width:100%;height:auto}figcaption{font-size:.9rem;color:#444}
pre{background:#f6f6f6;padding:.6rem;overflow-x:auto}
"""


@dataclass(frozen=True)
class Section:
    """A step of the page: its title, what it means in one line, facts (quantity, value), an
    optional table (header, rows), and an optional picture with a caption saying what to see."""

    title: str
    meaning: str
    facts: list[tuple[str, str]] = field(default_factory=list)
    table: tuple[list[str], list[list[str]]] | None = None
    picture: Path | None = None
    caption: str = ""


def _table(header: list[str], rows: list[list[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _figure(picture: Path, caption: str) -> str:
    data = base64.b64encode(picture.read_bytes()).decode("ascii")
    alt = html.escape(caption or picture.name)
    return (
        f'<figure><img src="data:image/png;base64,{data}" alt="{alt}">'
        f"<figcaption>{html.escape(caption)}</figcaption></figure>"
    )


def _section(s: Section) -> str:
    parts = [f"<h2>{html.escape(s.title)}</h2>", f'<p class="meaning">{html.escape(s.meaning)}</p>']
    if s.facts:
        parts.append(_table(["quantity", "value"], [[k, v] for k, v in s.facts]))
    if s.table is not None:
        parts.append(_table(*s.table))
    if s.picture is not None and s.picture.is_file():
        parts.append(_figure(s.picture, s.caption))
    return "\n".join(parts)


def write_report(
    path: Path, title: str, intro: str, sections: list[Section], commands: list[str]
) -> Path:
    """The page at ``path``: ``title``, an ``intro`` paragraph, the sections, and the commands
    that rerun it."""
    rerun = html.escape("\n".join(commands))
    page = (
        '<!doctype html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{html.escape(title)}</title><style>{STYLE}</style></head><body>"
        f"<h1>{html.escape(title)}</h1><p>{html.escape(intro)}</p>"
        + "\n".join(_section(s) for s in sections)
        + f"<h2>Run it again</h2><pre>{rerun}</pre></body></html>\n"
    )
    with atomic(path) as tmp:
        tmp.write_text(page)
    return path
