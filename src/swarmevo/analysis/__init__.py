"""swarmevo.analysis: the paper's figures and statistics from our results.

``make_report(results_dir, formats=("png", "svg"), out_dir=None)`` writes
``DIR/report/``; see ``swarmevo.analysis.report``.
"""

from swarmevo._extras import require

require("swarmevo.analysis", "analysis", "pandas", "pyarrow", "scipy", "statsmodels", "matplotlib")

from swarmevo.analysis.load import AnalysisWarning  # noqa: E402 - after the check, ResultsError, load_results
from swarmevo.analysis.report import make_report  # noqa: E402

__all__ = ["AnalysisWarning", "ResultsError", "load_results", "make_report"]
