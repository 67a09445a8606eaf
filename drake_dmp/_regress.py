"""A GPR over parameter vectors that passes constant columns through exactly.

Columns that do not vary over the examples (typically the start y0 when every demonstration
starts at the same configuration) carry no information about the query. Leaving them in the
GPR would still add a ``log|K|`` term per column to the summed marginal likelihood and bias the
shared hyperparameters, so they are stored as constants and re-inserted on prediction.
"""

from __future__ import annotations

import numpy as np

from drake_dmp.gpr import GPR, GprHyperparams

__all__ = ["ColumnGPR"]


class ColumnGPR:
    """GPR from queries (E, m) to vectors (E, p) with constant columns handled exactly."""

    def __init__(self, *, gpr: GPR | None, varying: np.ndarray, constants: np.ndarray):
        self.gpr = gpr
        self.varying = np.asarray(varying, dtype=np.intp)
        self.constants = np.ascontiguousarray(constants, dtype=float)
        self.output_dim = self.constants.shape[0]
        self._all_varying = gpr is not None and self.varying.size == self.output_dim

    @classmethod
    def fit(cls, X, Y, *, hyperparams: GprHyperparams | None = None, n_restarts: int = 4,
            seed: int = 0, rtol: float = 1e-12) -> "ColumnGPR":
        Y = np.asarray(Y, dtype=float)
        if Y.ndim != 2:
            raise ValueError(f"outputs must be 2-D (examples, parameters), got shape {Y.shape}")
        spread = np.ptp(Y, axis=0)
        scale = np.maximum(np.abs(Y).max(axis=0), 1.0)
        varying = np.flatnonzero(spread > rtol * scale)
        constants = Y[0].copy()
        if varying.size == 0:
            # Every example has the same parameters: nothing to regress.
            return cls(gpr=None, varying=varying, constants=constants)
        gpr = GPR.fit(X, Y[:, varying], hyperparams=hyperparams, n_restarts=n_restarts, seed=seed)
        return cls(gpr=gpr, varying=varying, constants=constants)

    @property
    def hyperparams(self) -> GprHyperparams | None:
        return None if self.gpr is None else self.gpr.hyperparams

    def predict(self, q) -> np.ndarray:
        """Mean (p,) for one query (m,), or (k, p) for a batch (k, m)."""
        if self._all_varying:
            return self.gpr.predict(q)
        q = np.asarray(q, dtype=float)
        out = np.broadcast_to(self.constants, q.shape[:-1] + (self.output_dim,)).copy()
        if self.gpr is not None:
            out[..., self.varying] = self.gpr.predict(q)
        return out

    def predict_with_variance(self, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(mean, var, normalized): var in output units (constant columns 0), normalized in [0, 1]."""
        q = np.asarray(q, dtype=float)
        mean = np.broadcast_to(self.constants, q.shape[:-1] + (self.output_dim,)).copy()
        var = np.zeros_like(mean)
        if self.gpr is None:
            return mean, var, np.zeros(q.shape[:-1])
        m, v = self.gpr.predict(q, return_var=True)
        mean[..., self.varying] = m
        var[..., self.varying] = v
        return mean, var, np.asarray(self.gpr.normalized_variance(q))

    def loo(self) -> np.ndarray:
        """Closed-form leave-one-out means (E, p) at the training queries."""
        if self.gpr is None:
            raise ValueError("leave-one-out needs examples whose parameters differ")
        mean, _ = self.gpr.loo()
        out = np.broadcast_to(self.constants, (mean.shape[0], self.output_dim)).copy()
        out[:, self.varying] = mean
        return out

    def to_arrays(self, prefix: str) -> dict:
        arrays = {f"{prefix}varying": self.varying, f"{prefix}constants": self.constants,
                  f"{prefix}has_gpr": np.array(self.gpr is not None)}
        if self.gpr is not None:
            arrays.update({f"{prefix}gpr.{k}": v for k, v in self.gpr.to_arrays().items()})
        return arrays

    @classmethod
    def from_arrays(cls, arrays: dict, prefix: str) -> "ColumnGPR":
        gpr = None
        if bool(arrays[f"{prefix}has_gpr"]):
            start = f"{prefix}gpr."
            gpr = GPR.from_arrays({k[len(start):]: v for k, v in arrays.items() if k.startswith(start)})
        return cls(gpr=gpr, varying=arrays[f"{prefix}varying"], constants=arrays[f"{prefix}constants"])
