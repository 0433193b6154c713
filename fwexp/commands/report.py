"""``python -m fwexp report runs=[DIR,...]``: Bøhn-format tables from evaluate runs.

Every ``metrics.json`` under the given directories (run dirs, multirun dirs, and their
``compare/<label>/`` subdirs) becomes one table row (:mod:`fwexp.eval.reporting`); the numbers
published by Bøhn et al. sit beside them as clearly labelled reference rows. With
``report.paper=DIR`` (``make paper``'s last step) it writes docs/PAPER.md's tables instead
(:mod:`fwexp.eval.paper_page`).
"""
from __future__ import annotations

import time
from pathlib import Path

from fwexp.eval import paper_figures, paper_page
from fwexp.eval.reporting import ReportError, build, find_runs, load_row, purpose


def _keep_previous(path: Path) -> None:
    """A report already at ``path`` is the user's: move it aside, never overwrite it."""
    if path.exists():
        stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(path.stat().st_mtime))
        kept = path.with_name(f"report-{stamp}.md")
        path.rename(kept)
        print(f"report: kept the previous report as {kept}")


def check(cfg, env=None) -> None:
    """Before Hydra starts: there must be runs, and rows to report among them (or the paper's
    folder and page)."""
    if cfg.report.paper:
        find_runs([cfg.report.paper])
        if cfg.report.page and not Path(cfg.report.page).expanduser().is_file():
            raise ReportError(f"report.page: no file '{cfg.report.page}'")
        return
    rows = [load_row(p) for p in find_runs(list(cfg.runs))]
    if not cfg.report.include_tuning and all(purpose(r["scenarios"]) == "tuning" for r in rows):
        raise ReportError("runs: only tuning-set runs found (report.include_tuning=true to report them)")


def run(cfg, out_dir: Path) -> dict:
    """Write report.md into ``report.out`` (or ``out_dir``, the run dir)."""
    out_dir = Path(cfg.report.out).expanduser() if cfg.report.out else out_dir
    if cfg.report.paper:
        return paper(Path(cfg.report.paper).expanduser(), out_dir, cfg.report.page, cfg.report.figures)
    text = build(list(cfg.runs), out_dir.resolve(), cfg.report.title, cfg.report.reference,
                 cfg.report.include_tuning)
    out_dir.mkdir(parents=True, exist_ok=True)
    _keep_previous(out_dir / "report.md")
    (out_dir / "report.md").write_text(text)
    print(f"report: {out_dir / 'report.md'}")
    return {"report": str(out_dir / "report.md")}


def paper(root: Path, out_dir: Path, page: str | None, figures: str | None = None) -> dict:
    """docs/PAPER.md's tables from a ``make paper`` folder, each ``out_dir/<name>.md``; spliced into
    ``page`` when given (written only once every table found its block); its figures into ``figures``."""
    written = paper_page.write(root, out_dir)
    print(f"report: {len(written)} tables of the paper page in {out_dir}")
    if page:
        path = Path(page).expanduser()
        text = paper_page.splice(path.read_text(), {name: p.read_text() for name, p in written.items()})
        path.write_text(text)
        print(f"report: spliced them into {path}")
    drawn: dict = {}
    if figures:
        drawn, skipped = paper_figures.write(root, Path(figures).expanduser())
        print(f"report: {len(drawn)} figures of the paper page in {figures}"
              + (f"; no runs for {', '.join(skipped)}" if skipped else ""))
    return {"tables": {name: str(p) for name, p in written.items()}, "figures": {n: str(p) for n, p in drawn.items()}}
