"""Plots and the one-page HTML report, from a recording or an experiment result.

``load_input`` reads either; ``write_figures`` draws the PNGs (``figures.SIZES``);
``write_report`` writes the HTML page with the figures embedded and the key numbers.
"""

from typing import TYPE_CHECKING, Any

from .data import (
    ExperimentData,
    RecordingData,
    ReportInputError,
    load_experiment,
    load_input,
    load_recording,
)

if TYPE_CHECKING:
    from .figures import SIZES, write_figures
    from .html import write_report


def __getattr__(name: str) -> Any:
    # matplotlib on first use: `replay`, `info` and `plot`'s checks of their input (and
    # report.progress) do not draw, and importing it costs a second of CPU
    if name in ("SIZES", "write_figures"):
        from . import figures

        return getattr(figures, name)
    if name == "write_report":
        from .html import write_report

        return write_report
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["SIZES", "ExperimentData", "RecordingData", "ReportInputError",
           "load_experiment", "load_input", "load_recording", "write_figures",
           "write_report"]
