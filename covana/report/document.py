"""A report as a document: blocks (headings, paragraphs, figures, tables) rendered to
HTML and Markdown, and written as a folder atomically.

:class:`ReportDocument` writes ``index.html`` (self-contained: figures embedded
as base64 PNG) and ``README.md`` with ``fig-*.png`` beside it.  A report folder
is written into a temporary folder beside the destination and swapped in when
complete, so a failed run never destroys an earlier report.  An existing
destination is replaced only when it is empty or an earlier covana report (it
holds the marker file :data:`MARKER`).  :class:`Steps` prints one status line
per step and keeps the timings.
"""

from __future__ import annotations

import base64
import html
import io
import os
import re
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from covana.errors import CovanaValueError

#: Marker file that identifies a folder written by covana report.
MARKER = ".covana-report"


class Steps:
    """One status line per step on stderr (``covana report: [i/n] what``) and timings."""

    def __init__(self, total: int, enabled: bool):
        self.total, self.enabled, self.i = total, enabled, 0
        self.log: list[tuple[str, float]] = []
        self._t = None
        self._what = None

    def __call__(self, what: str):
        self._close()
        self.i += 1
        self._what, self._t = what, time.perf_counter()
        if self.enabled:
            print(f"covana report: [{self.i}/{self.total}] {what}", file=sys.stderr, flush=True)

    def _close(self):
        if self._what is not None:
            self.log.append((self._what, time.perf_counter() - self._t))
            self._what = None

    def done(self):
        self._close()


# ---------------------------------------------------------------------------
# the document: blocks rendered to HTML and Markdown
# ---------------------------------------------------------------------------
def _fmt_cell(x, floatfmt: str) -> str:
    if x is None:
        return ""
    if isinstance(x, (bool, np.bool_)):
        return "pass" if x else "FAIL"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        if not np.isfinite(x):
            return "—"
        return format(float(x), floatfmt)
    return str(x)


_CODE = re.compile(r"`([^`]+)`")


def _inline_html(text: str) -> str:
    parts = _CODE.split(text)
    return "".join(f"<code>{html.escape(p)}</code>" if i % 2 else html.escape(p) for i, p in enumerate(parts))


_CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; max-width: 1100px;
       margin: 2em auto; padding: 0 1em; color: #222; line-height: 1.45; }
h1 { font-size: 1.7em; border-bottom: 2px solid #ccc; padding-bottom: .2em; }
h2 { font-size: 1.35em; margin-top: 2em; border-bottom: 1px solid #ddd; }
h3 { font-size: 1.1em; margin-top: 1.5em; }
figure { margin: 1.5em 0; }
figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: .9em; color: #555; margin-top: .3em; }
table { border-collapse: collapse; font-size: .85em; margin: .5em 0 1.5em; }
th, td { border: 1px solid #ccc; padding: .25em .55em; text-align: right; vertical-align: top; }
th { background: #f3f3f3; }
td:first-child, th:first-child { text-align: left; }
table.text td { text-align: left; }
td.fail { color: #b00; font-weight: bold; }
td.pass { color: #070; }
code { background: #f4f4f4; padding: 0 .2em; }
p.note { font-size: .9em; color: #555; }
"""


@dataclass
class _Figure:
    name: str
    png: bytes
    caption: str


@dataclass
class _Table:
    key: str
    title: str
    header: list
    rows: list
    note: str = ""
    text: bool = False


class ReportDocument:
    """A report as a list of blocks (headings, paragraphs, figures, tables), written
    as ``index.html`` (self-contained) and ``README.md`` with ``fig-*.png``."""

    def __init__(self, title: str, dpi: int = 110):
        self.title = title
        self.dpi = dpi
        self.blocks: list = []
        #: seconds spent computing and laying out the report
        self.runtime_s = float("nan")
        #: extra text files written beside the pages (name -> text), e.g. the run's timings
        self.files: dict[str, str] = {}

    def attach(self, name: str, text: str):
        """Write ``text`` as the file ``name`` into the report folder (not part of the pages)."""
        if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", name) or name in ("README.md", "index.html", MARKER):
            raise CovanaValueError(f"attach: {name!r} is not a plain file name of its own for the report folder")
        self.files[name] = text

    def heading(self, text: str, level: int = 2):
        self.blocks.append(("h", level, text))

    def para(self, text: str, note: bool = False):
        self.blocks.append(("p", text, note))

    def figure(self, name: str, fig, caption: str):
        """Render a Figure to PNG now (``name`` without extension, e.g. ``fig-6-stationary``)."""
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=self.dpi)
        self.blocks.append(_Figure(name, buf.getvalue(), caption))

    def table(self, key: str, title: str, df, *, note: str = "", floatfmt: str = ".4g", text: bool = False):
        header = [str(c) for c in df.columns]
        rows = [[_fmt_cell(x, floatfmt) for x in r] for r in df.itertuples(index=False, name=None)]
        self.blocks.append(_Table(key, title, header, rows, note, text))

    @property
    def figures(self):
        return [b for b in self.blocks if isinstance(b, _Figure)]

    @property
    def tables(self):
        return [b for b in self.blocks if isinstance(b, _Table)]

    # -- rendering -----------------------------------------------------------
    def to_html(self) -> str:
        out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
               f"<title>{html.escape(self.title)}</title>", f"<style>{_CSS}</style></head><body>",
               f"<h1>{html.escape(self.title)}</h1>"]
        for b in self.blocks:
            if isinstance(b, _Figure):
                data = base64.b64encode(b.png).decode("ascii")
                out.append(f'<figure id="{b.name}"><img alt="{html.escape(b.name)}" '
                           f'src="data:image/png;base64,{data}"><figcaption>{_inline_html(b.caption)}'
                           "</figcaption></figure>")
            elif isinstance(b, _Table):
                out.append(f"<h3>{_inline_html(b.title)}</h3>")
                cls = ' class="text"' if b.text else ""
                out.append(f'<table id="{b.key}"{cls}><thead><tr>'
                           + "".join(f"<th>{html.escape(h)}</th>" for h in b.header) + "</tr></thead><tbody>")
                for r in b.rows:
                    cells = []
                    for c in r:
                        k = ' class="fail"' if c == "FAIL" else (' class="pass"' if c == "pass" else "")
                        cells.append(f"<td{k}>{html.escape(c)}</td>")
                    out.append("<tr>" + "".join(cells) + "</tr>")
                out.append("</tbody></table>")
                if b.note:
                    out.append(f'<p class="note">{_inline_html(b.note)}</p>')
            elif b[0] == "h":
                out.append(f"<h{b[1]}>{_inline_html(b[2])}</h{b[1]}>")
            else:
                cls = ' class="note"' if b[2] else ""
                out.append(f"<p{cls}>{_inline_html(b[1])}</p>")
        out.append("</body></html>")
        return "\n".join(out) + "\n"

    def to_markdown(self) -> str:
        esc = lambda s: s.replace("|", "\\|")  # noqa: E731
        out = [f"# {self.title}", ""]
        for b in self.blocks:
            if isinstance(b, _Figure):
                out += [f"![{b.name}]({b.name}.png)", "", f"*{b.caption}*", ""]
            elif isinstance(b, _Table):
                out += [f"**{b.title}**", ""]
                out.append("| " + " | ".join(esc(h) for h in b.header) + " |")
                out.append("|" + "|".join(":---" if (i == 0 or b.text) else "---:" for i in range(len(b.header))) + "|")
                for r in b.rows:
                    out.append("| " + " | ".join(esc(c) for c in r) + " |")
                out.append("")
                if b.note:
                    out += [f"*{b.note}*", ""]
            elif b[0] == "h":
                out += ["#" * b[1] + " " + b[2], ""]
            else:
                out += [f"*{b[1]}*" if b[2] else b[1], ""]
        return "\n".join(out)

    # -- writing -------------------------------------------------------------
    def write(self, out_dir) -> Path:
        """Write the report folder atomically: into a temporary folder beside ``out_dir``,
        swapped in when every file is complete.

        Raises
        ------
        CovanaValueError
            When ``out_dir`` is a file, or a non-empty folder that is not an
            earlier covana report (it would be replaced as a whole).
        """
        out = Path(out_dir)
        check_destination(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
        try:
            for f in self.figures:
                (tmp / f"{f.name}.png").write_bytes(f.png)
            (tmp / "README.md").write_text(self.to_markdown(), encoding="utf-8")
            (tmp / "index.html").write_text(self.to_html(), encoding="utf-8")
            for name, text in self.files.items():
                (tmp / name).write_text(text, encoding="utf-8")
            (tmp / MARKER).write_text("written by covana report; this folder is replaced as a whole\n",
                                      encoding="utf-8")
            os.chmod(tmp, 0o755)
            _swap_in(tmp, out)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return out


def check_destination(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise CovanaValueError(f"--out: {str(out)!r} is a file; give a folder for the report")
    if out.is_dir() and any(out.iterdir()) and not (out / MARKER).exists():
        raise CovanaValueError(f"--out: {str(out)!r} is a non-empty folder that is not a covana report "
                               "(it would be replaced as a whole); give a new or empty folder")
    if out.resolve() == Path.cwd().resolve():
        raise CovanaValueError("--out: the report folder must not be the current directory; give a sub-folder")


def _swap_in(tmp: Path, out: Path) -> None:
    """Replace ``out`` by ``tmp``: the old folder is moved aside first and removed last."""
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".old", dir=out.parent))
        old.rmdir()
        os.replace(out, old)
    try:
        os.replace(tmp, out)
    except BaseException:
        if old is not None:
            os.replace(old, out)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
