"""Moved to :mod:`drake_dmp.results` (kept while imports move)."""
from drake_dmp.results import *  # noqa: F401,F403
from drake_dmp.results import ExperimentResult, load_result, log_dir, save_result  # noqa: F401
