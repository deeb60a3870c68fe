"""Reproduce the paper's numerical example (Mijailovic & Selmic, AD-16, section 4, Figs. 6-11):
``python -m crane_env.paper --out DIR`` (see ``crane_env.paper.__main__``).

    cases     the paper's reported figures and the choices made for its cases
    runs      running the cases on the model, figures of merit, comparison with the paper
    figures   Figs. 6-11 from the runs
    report    report.md, the parameter and frequency tables of docs/model.md, --update-doc
"""

from .cases import C_L_EQUAL, CASE_CHOICES, FIGURE_FILES, PAPER_FIGURES, REPORT_FILES, REPORT_MARKER, PaperFigure
from .figures import make_figures
from .report import (
    bilateral_aside,
    comparison_table,
    explanations,
    frequency_table,
    parameter_table,
    runs_table,
    update_doc,
    write_report,
)
from .runs import Run, c_L_to_match, compare, operation_start, run_all, run_metrics, simulate_case, static_tilt_deg

__all__ = ["C_L_EQUAL", "CASE_CHOICES", "FIGURE_FILES", "PAPER_FIGURES", "REPORT_FILES", "REPORT_MARKER",
           "PaperFigure", "Run", "bilateral_aside", "c_L_to_match", "compare", "comparison_table", "explanations",
           "frequency_table", "make_figures", "operation_start", "parameter_table", "run_all", "run_metrics",
           "runs_table", "simulate_case", "static_tilt_deg", "update_doc", "write_report"]
