"""The paper's experiments as packages (``run(config)`` -> ExperimentResult, ``write_report``);
the ``drake-dmp`` subcommands (:mod:`drake_dmp.cli`) are their command lines. See docs/ARCHITECTURE.md."""

from drake_dmp.config import load_sized_config

__all__ = ["load_sized_config"]
