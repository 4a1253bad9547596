"""Work-precision reports: tables and error-against-run-time plots.

Every validation case returns a :class:`Report`; :func:`write_report` turns it into
``<out>/<name>.md`` (a Markdown table with a one-paragraph conclusion),
``<out>/<name>.csv`` and ``<out>/<name>.png`` (log-log error against wall time,
one line per series).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class Report:
    """Result of one validation case.

    Parameters
    ----------
    name : str
        File stem and title.
    rows : list of dict
        One dict per run; the same keys in every row.  Rows that carry
        ``error`` and ``wall_time_s`` are plotted, grouped by ``series``.
    summary : str
        What was checked and what came out, in words and numbers.
    passed : bool
        Whether the case met its own acceptance criterion.
    """

    name: str
    rows: list[dict] = field(default_factory=list)
    summary: str = ""
    passed: bool = True
    extra_figures: list[str] = field(default_factory=list)


def _fmt(v):
    if isinstance(v, float):
        if v == 0 or (1e-3 <= abs(v) < 1e5):
            return f"{v:.6g}"
        return f"{v:.3e}"
    return str(v)


def markdown_table(rows: list[dict]) -> str:
    """Rows of dicts as a Markdown table (keys of the first row as columns)."""
    if not rows:
        return "(no rows)\n"
    keys = list(rows[0])
    for r in rows[1:]:
        keys += [k for k in r if k not in keys]
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r.get(k, "")) for k in keys) + " |")
    return "\n".join(lines) + "\n"


def plot_work_precision(rows: list[dict], path: Path, title: str = "") -> bool:
    """Log-log error against wall time, one line per ``series``; False if nothing to plot."""
    pts = [r for r in rows if _positive(r.get("error")) and _positive(r.get("wall_time_s"))]
    if not pts:
        return False
    # the object API on an Agg canvas: never pyplot, so the caller's backend is left alone
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4.5))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    series: dict[str, list[dict]] = {}
    for r in pts:
        series.setdefault(str(r.get("series", "")), []).append(r)
    for label, rs in series.items():
        rs = sorted(rs, key=lambda r: r["wall_time_s"])
        ax.loglog([r["wall_time_s"] for r in rs], [r["error"] for r in rs], "o-", label=label or None)
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("error")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    if any(series):
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return True


def _positive(v) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v) and v > 0


def write_report(report: Report, out: Path) -> dict:
    """Write the Markdown, CSV and PNG of ``report`` into ``out``; return an index entry."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    png = out / f"{report.name}.png"
    has_plot = plot_work_precision(report.rows, png, title=report.name)
    if report.rows:
        keys = list(report.rows[0])
        for r in report.rows[1:]:
            keys += [k for k in r if k not in keys]
        with open(out / f"{report.name}.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            w.writerows(report.rows)
    md = [f"# {report.name}", "", f"**{'PASS' if report.passed else 'FAIL'}**", "", report.summary, "",
          markdown_table(report.rows)]
    if has_plot:
        md.append(f"![error against run time]({png.name})\n")
    for fig in report.extra_figures:
        md.append(f"![]({fig})\n")
    (out / f"{report.name}.md").write_text("\n".join(md))
    entry = {"name": report.name, "passed": report.passed, "summary": report.summary,
             "rows": len(report.rows)}
    (out / f"{report.name}.json").write_text(json.dumps({**entry, "table": report.rows}, indent=1, default=str))
    return entry
