"""The human-readable build report (``report.md``): one section per build step, every artifact linked."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from .build import BuildContext


def fmt(x: Any, digits: int = 5) -> str:
    """Format a number with ``digits`` significant digits for a report table."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return str(x)
    if isinstance(x, int):
        return str(x)
    return f"{x:.{digits}g}"


def table(rows: list[tuple[str, Any, str]] | list[list[Any]], header: tuple[str, ...] = ("quantity", "value", "unit")) -> str:
    """A Markdown table from rows of cells (numbers formatted by :func:`fmt`)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        lines.append("| " + " | ".join(fmt(c) for c in r) + " |")
    return "\n".join(lines) + "\n"


def write_report(ctx: "BuildContext", summary: dict[str, Any]) -> None:
    """Write ``report.md`` into the build directory from the steps' sections.

    Parameters
    ----------
    ctx : BuildContext
        The finished build (results of every step).
    summary : dict
        The summary about to be written to ``summary.json``.
    """
    d = ctx.design
    parts = [f"# Tag build report: {d.name}\n",
             f"Design file: `{d.source_label}` · tagdesign {summary.get('tagdesign_version')} · "
             "figures in SI or with the unit in their name; CAD in millimetres.\n",
             "Machine-readable figures: [`summary.json`](summary.json).\n"]
    toc = []
    body = []
    for name, res in ctx.results.items():
        title = res.title or name
        anchor = title.lower().replace(" ", "-")
        toc.append(f"- [{title}](#{anchor})")
        body.append(f"## {title}\n")
        if res.report_md:
            body.append(res.report_md.rstrip() + "\n")
        if res.artifacts:
            body.append("Artifacts: " + ", ".join(f"[`{a}`]({a})" for a in res.artifacts) + "\n")
    parts.append("\n".join(toc) + "\n")
    parts.extend(body)
    (ctx.out_dir / "report.md").write_text("\n".join(parts), encoding="utf-8")
