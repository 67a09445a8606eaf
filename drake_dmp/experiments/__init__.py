"""The paper's experiments as packages (``run(config)`` -> ExperimentResult, ``write_report``);
`scenarios/` holds their command lines. See docs/ARCHITECTURE.md."""

from drake_dmp.config import load_sized_config

__all__ = ["load_sized_config"]
