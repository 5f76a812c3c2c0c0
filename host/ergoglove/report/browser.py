"""A headless Chromium for the report: the PDF of the page (Chromium's own print), and
the flags that keep it from touching the network or the user's profile."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
# No GPU, no sandbox (containers and CI run as root), nothing fetched or synced.
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run",
         "--disable-default-apps", "--mute-audio")


class BrowserError(Exception):
    """No usable Chromium, or it failed; the text is for the user."""


def find_chromium() -> str | None:
    env = os.environ.get("ERGOGLOVE_CHROMIUM")
    if env:
        return env if shutil.which(env) else None
    for n in NAMES:
        p = shutil.which(n)
        if p:
            return p
    return None


def print_pdf(page: Path, pdf: Path, timeout_s: float = 60.0) -> Path:
    """``page`` (an HTML file) printed to ``pdf`` by headless Chromium, A4, no header."""
    exe = find_chromium()
    if exe is None:
        raise BrowserError("no Chromium found (install the 'chromium' package, or set "
                           "ERGOGLOVE_CHROMIUM)")
    tmp_pdf = pdf.with_name(pdf.name + ".tmp")
    with tempfile.TemporaryDirectory(prefix="ergoglove-chromium-") as prof:
        cmd = [exe, *FLAGS, f"--user-data-dir={prof}", "--no-pdf-header-footer",
               f"--print-to-pdf={tmp_pdf}", page.resolve().as_uri()]
        try:
            p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s,
                               check=False)
        except subprocess.TimeoutExpired:
            raise BrowserError(f"Chromium did not print {page} within {timeout_s:.0f} s"
                               ) from None
    if p.returncode != 0 or not tmp_pdf.is_file() or tmp_pdf.stat().st_size == 0:
        tmp_pdf.unlink(missing_ok=True)
        last = (p.stderr.strip().splitlines() or ["no output"])[-1]
        raise BrowserError(f"Chromium could not print the report (exit {p.returncode}): "
                           f"{last}")
    tmp_pdf.replace(pdf)
    return pdf
