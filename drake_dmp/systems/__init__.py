"""Drake LeafSystems and diagram builders of drake_dmp (they call the numerical core)."""
