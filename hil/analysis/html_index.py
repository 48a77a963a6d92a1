"""A study's ``index.html``: its ``README.md`` (tables, figures) as a page a browser opens.

``hil paper``, ``hil robust``, ``hil montecarlo``, ``hil attacks``, ``hil faults`` and ``hil
tune`` write their findings as Markdown beside their PNGs; this renders that same text with
Python-Markdown (its ``tables`` extension), so the page and the README never disagree. The
figures stay files beside it (relative links): the folder opens from disk, no network.
"""

from __future__ import annotations

import html
import os
from pathlib import Path

import markdown

__all__ = ["write_index"]

_STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:1em auto;padding:0 1em}"
          "table{border-collapse:collapse;font-size:90%}td,th{border:1px solid #bbb;"
          "padding:2px 6px}img{max-width:100%}code{background:#f4f4f4}")


def write_index(out_dir: str | Path, title: str) -> Path:
    """``out_dir/index.html`` from ``out_dir/README.md``, written atomically."""
    d = Path(out_dir)
    body = markdown.markdown((d / "README.md").read_text(encoding="utf-8"),
                             extensions=["tables"], output_format="html")
    page = (f"<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>{html.escape(title)}"
            f"</title><style>{_STYLE}</style></head><body>\n{body}\n</body></html>\n")
    target = d / "index.html"
    partial = d / "index.html.partial"
    partial.write_text(page, encoding="utf-8")
    os.replace(partial, target)
    return target
