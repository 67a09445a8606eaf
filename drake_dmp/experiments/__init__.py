"""The paper's experiments as library functions; `scenarios/` holds their command lines."""
