"""A tiny HTML page builder: escaped text, tables, figures; inline CSS, no scripts, no network.

Images are referenced by file name relative to the page (they live next to it in ``report/``);
links point only to files inside ``report/`` (the model files are copied into ``report/models/``).
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from dataclasses import dataclass, field

CSS = """
body { font-family: -apple-system, 'Segoe UI', Helvetica, Arial, sans-serif; margin: 0 auto; max-width: 1180px;
       padding: 0 18px 40px; color: #1a1a1a; line-height: 1.45; }
h1 { font-size: 1.6em; border-bottom: 2px solid #1f6fb4; padding-bottom: 4px; }
h2 { font-size: 1.25em; margin-top: 2em; border-bottom: 1px solid #ccc; }
h3 { font-size: 1.05em; margin-top: 1.4em; }
nav { font-size: 0.92em; background: #f4f6f8; padding: 6px 10px; border-radius: 4px; }
nav a { margin-right: 12px; }
table { border-collapse: collapse; margin: 8px 0 14px; font-size: 0.88em; }
th, td { border: 1px solid #d0d4d8; padding: 3px 8px; text-align: right; vertical-align: top; }
th { background: #eef1f4; }
td.l, th.l { text-align: left; }
pre { background: #f7f7f7; border: 1px solid #e1e1e1; padding: 8px 10px; overflow-x: auto; font-size: 0.86em; }
figure { margin: 10px 0 18px; }
figure img { max-width: 100%; border: 1px solid #e5e5e5; }
figcaption { font-size: 0.88em; color: #444; }
.side { display: flex; gap: 18px; flex-wrap: wrap; }
.side > div { flex: 1 1 520px; min-width: 0; }
.warn { color: #8a4b00; }
.muted { color: #666; font-size: 0.9em; }
"""


def esc(text: object) -> str:
    """HTML-escaped ``str(text)``."""
    return html.escape(str(text), quote=True)


def table(header: Sequence[str], rows: Sequence[Sequence[object]], *, left: int = 1, caption: str = "") -> str:
    """A table; the first ``left`` columns are left-aligned; cells are escaped (pass str for formatted numbers)."""
    def cls(j: int) -> str:
        return ' class="l"' if j < left else ""

    head = "".join(f"<th{cls(j)}>{esc(h)}</th>" for j, h in enumerate(header))
    body = "\n".join("<tr>" + "".join(f"<td{cls(j)}>{esc(c)}</td>" for j, c in enumerate(r)) + "</tr>" for r in rows)
    cap = f"<caption class=\"muted\">{esc(caption)}</caption>" if caption else ""
    return f"<table>{cap}<thead><tr>{head}</tr></thead>\n<tbody>\n{body}\n</tbody></table>"


def figure(src: str, caption: str, alt: str | None = None) -> str:
    """An image (file name relative to the page) with a caption."""
    return (f'<figure><img src="{esc(src)}" alt="{esc(alt or caption)}">'
            f"<figcaption>{esc(caption)}</figcaption></figure>")


def pre(text: str) -> str:
    return f"<pre>{esc(text)}</pre>"


def para(text: str, cls: str = "") -> str:
    c = f' class="{esc(cls)}"' if cls else ""
    return f"<p{c}>{esc(text)}</p>"


def link(href: str, text: str) -> str:
    return f'<a href="{esc(href)}">{esc(text)}</a>'


@dataclass
class Page:
    """Sections of raw HTML fragments, rendered with a table of contents."""

    title: str
    subtitle: str = ""
    sections: list[tuple[str, str, list[str]]] = field(default_factory=list)  # (anchor, heading, parts)

    def section(self, anchor: str, heading: str) -> list[str]:
        """Start a section; append HTML fragments to the returned list."""
        parts: list[str] = []
        self.sections.append((anchor, heading, parts))
        return parts

    def render(self) -> str:
        nav = " ".join(link(f"#{a}", h) for a, h, _ in self.sections)
        body = "\n".join(f'<section id="{esc(a)}">\n<h2>{esc(h)}</h2>\n' + "\n".join(parts) + "\n</section>"
                         for a, h, parts in self.sections)
        sub = f'<p class="muted">{esc(self.subtitle)}</p>' if self.subtitle else ""
        return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
                f"<title>{esc(self.title)}</title>\n<style>{CSS}</style>\n</head>\n<body>\n"
                f"<h1>{esc(self.title)}</h1>\n{sub}\n<nav>{nav}</nav>\n{body}\n</body>\n</html>\n")
