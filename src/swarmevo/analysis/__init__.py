"""swarmevo.analysis: the paper's figures and statistics from our results.

``make_report(results_dir, formats=("png", "svg"), out_dir=None)`` writes
``DIR/report/``; see ``swarmevo.analysis.report``.
"""

from swarmevo.analysis.load import AnalysisWarning, ResultsError, load_results
from swarmevo.analysis.report import make_report

__all__ = ["AnalysisWarning", "ResultsError", "load_results", "make_report"]
