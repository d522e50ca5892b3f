"""One static HTML page for a sweep: its tables and figures (PNG files beside the page).

The page carries a small script that, once the page has loaded, sets
``data-images-loaded`` on <body> to "yes" when every <img> decoded (naturalWidth > 0),
"broken" when one did not, so a headless browser can check that the page renders with
its pictures (tests/test_sweep_report.py does, in Chromium).
"""

from __future__ import annotations

import html
from dataclasses import dataclass
from pathlib import Path

from reports.records import atomic_write_text

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2rem auto; max-width: 1200px;
       color: #222; padding: 0 1rem; }
h1 { font-size: 1.5rem; } h2 { font-size: 1.2rem; margin-top: 2rem; }
table.results { border-collapse: collapse; font-size: 0.85rem; margin: 0.5rem 0; }
table.results th, table.results td { border-bottom: 1px solid #ccc; padding: 0.25rem 0.5rem;
       text-align: right; white-space: nowrap; }
table.results th { background: #f3f3f3; }
.scroll { overflow-x: auto; } .note, .meta { color: #555; font-size: 0.85rem; }
figure { margin: 1rem 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { color: #555; font-size: 0.85rem; } .problem { color: #a33; }
"""

_CHECK = """
<script>
function oihCheckImages() {
  const imgs = Array.from(document.images);
  const broken = imgs.some(i => i.complete && i.naturalWidth === 0);
  const done = imgs.every(i => i.complete && i.naturalWidth > 0);
  document.body.dataset.imageCount = String(imgs.length);
  document.body.dataset.imagesLoaded = broken ? "broken" : (done ? "yes" : "pending");
}
window.addEventListener("load", oihCheckImages);
</script>
"""


@dataclass
class Section:
    """A heading with an HTML table, or a figure file (relative to the page), or a problem."""

    heading: str
    table_html: str = ""
    image: str = ""
    caption: str = ""
    problem: str = ""


def write_page(out_dir: str | Path, title: str, meta: str, sections: list[Section]) -> Path:
    """Write OUT_DIR/index.html; figures must already be inside OUT_DIR."""
    parts = [f"<h1>{html.escape(title)}</h1>", f"<p class=\"meta\">{html.escape(meta)}</p>"]
    for s in sections:
        parts.append(f"<h2>{html.escape(s.heading)}</h2>")
        if s.table_html:
            parts.append(f"<div class=\"scroll\">{s.table_html}</div>")
        if s.image:
            parts.append(f"<figure><img src=\"{html.escape(s.image)}\" alt=\""
                         f"{html.escape(s.heading)}\"><figcaption>{html.escape(s.caption)}"
                         "</figcaption></figure>")
        if s.problem:
            parts.append(f"<p class=\"problem\">{html.escape(s.problem)}</p>")
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{_STYLE}</style>{_CHECK}</head>\n"
            "<body data-images-loaded=\"pending\">\n" + "\n".join(parts) + "\n</body></html>\n")
    out = Path(out_dir) / "index.html"
    atomic_write_text(out, page)
    return out
