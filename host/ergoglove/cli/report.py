"""``ergoglove report IN --out FILE.html``: a one-page HTML report of a recording or an
experiment result, the figures embedded."""

from __future__ import annotations

import argparse
from pathlib import Path

from ._common import CliError, add_force_arg, refuse_overwrite
from .plot import load


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "report", help="one-page HTML report of a recording or an experiment",
        description="Write a single HTML file with the key numbers (duration, samples, "
        "gaps, mean and max scores, time in each action level, decisions per cause - or, "
        "for an experiment, the mean score per target and mode) and the figures of "
        "`ergoglove plot`, embedded.")
    p.add_argument("input", metavar="IN", help="a recording (.mcap) or experiment (.json)")
    p.add_argument("--out", "-o", required=True, metavar="FILE.html", help="the page to write")
    p.add_argument("--pdf", metavar="FILE.pdf",
                   help="also print the page to a PDF with headless Chromium")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    add_force_arg(p)
    p.set_defaults(run=run)


def run(a: argparse.Namespace) -> int:
    from ..report import write_report

    out = Path(a.out)
    if out.is_dir():
        raise CliError(f"--out {out} is a directory; give a file name")
    if not out.parent.is_dir():
        raise CliError(f"--out: directory {out.parent} does not exist")
    pdf = Path(a.pdf) if a.pdf else None
    if pdf is not None and (pdf.is_dir() or not pdf.parent.is_dir()):
        raise CliError(f"--pdf {pdf}: not a file in an existing directory")
    refuse_overwrite(out, a.force)
    data = load(a.input, a.quiet)
    write_report(data, out)
    print(out)
    if pdf is not None:
        from ..report.browser import BrowserError, print_pdf
        try:
            print(print_pdf(out, pdf))
        except BrowserError as e:
            raise CliError(str(e)) from None
    return 0
