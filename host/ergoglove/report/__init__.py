"""Plots and the one-page HTML report, from a recording or an experiment result.

``load_input`` reads either; ``write_figures`` draws the PNGs (``figures.SIZES``);
``write_report`` writes the HTML page with the figures embedded and the key numbers.
"""

from .data import (
    ExperimentData,
    RecordingData,
    ReportInputError,
    load_experiment,
    load_input,
    load_recording,
)
from .figures import SIZES, write_figures
from .html import write_report

__all__ = ["SIZES", "ExperimentData", "RecordingData", "ReportInputError",
           "load_experiment", "load_input", "load_recording", "write_figures",
           "write_report"]
