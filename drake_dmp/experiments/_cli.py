"""Moved to :mod:`drake_dmp._cli` (kept while imports move)."""
from drake_dmp._cli import *  # noqa: F401,F403
from drake_dmp._cli import report_only, save_and_report  # noqa: F401
