"""Drake LeafSystems that query an MPG: continuously (cached) or sampled at a fixed period.

Both call the MPG once per prediction (:meth:`drake_dmp.mpg.MPG.query_vector_with_variance`,
one kernel row for the mean and the variance) and never repeat the GPR math. The parameter vector follows the layout of
:meth:`drake_dmp.dmp.DmpParams.to_vector`, [tau, g, y0, w]; it is passed on unvalidated
(a ``DmpSystem`` downstream rejects a non-positive tau with a clear error).
"""

from __future__ import annotations


import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem, ValueProducer

from drake_dmp._validate import is_zero as _is_zero, positive_finite as _positive_finite
from drake_dmp.mpg import MPG

__all__ = ["GprQuerySystem", "SampledGprQuerySystem"]


def _check_mpg(mpg, who: str) -> MPG:
    if not isinstance(mpg, MPG):
        raise ValueError(f"{who}: expected an MPG, got {type(mpg).__name__}")
    return mpg


def _predict(mpg: MPG, q, who: str, context):
    """(mean (p,), var (p,), normalized variance (1,)) for one query: one GPR call."""
    try:
        mean, var, normalized = mpg.query_vector_with_variance(q)
    except ValueError as err:  # e.g. a non-finite query from vision
        raise ValueError(f"{who}: input 'query' at t = {context.get_time():g} s: {err}") from None
    return mean, var, np.array([float(normalized)])


class GprQuerySystem(LeafSystem):
    """Generalizes DMP parameters to the query on its input, with no delay.

    .. pydrake_system::

        name: GprQuerySystem
        input_ports:
        - query
        output_ports:
        - dmp_params
        - variance
        - param_variance

    ``query`` (m = ``mpg.query_dim``): the task parameters. ``dmp_params`` (p): the generalized
    parameter vector [tau, g, y0, w] (= ``mpg.query_vector(query)``); ``variance`` (1): the
    normalized shared predictive variance in [0, 1] (= ``mpg.normalized_variance(query)``);
    ``param_variance`` (p): the variance of each parameter in its own units (0 for parameters
    that are the same in every example).

    One prediction per query value: a cache entry that depends on the ``query`` input only
    holds (mean, var, normalized), and the three outputs read it. All outputs have direct
    feedthrough from ``query``.
    """

    def __init__(self, mpg: MPG):
        super().__init__()
        self._mpg = _check_mpg(mpg, "GprQuerySystem")
        p = mpg.param_size
        self._query_port = self.DeclareVectorInputPort("query", mpg.query_dim)
        self._prediction = self.DeclareCacheEntry(
            "GPR prediction (mean, var, normalized variance) at the query",
            ValueProducer(allocate=lambda: AbstractValue.Make(None), calc=self._calc_prediction),
            prerequisites_of_calc={self._query_port.ticket()})
        tickets = {self._prediction.ticket()}
        self.DeclareVectorOutputPort("dmp_params", p, self._calc_dmp_params, prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("variance", 1, self._calc_variance, prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("param_variance", p, self._calc_param_variance,
                                     prerequisites_of_calc=tickets)

    @property
    def mpg(self) -> MPG:
        return self._mpg

    def _calc_prediction(self, context, value):
        value.set_value(_predict(self._mpg, self._query_port.Eval(context), "GprQuerySystem", context))

    def _calc_dmp_params(self, context, output):
        output.SetFromVector(self._prediction.Eval(context)[0])

    def _calc_param_variance(self, context, output):
        output.SetFromVector(self._prediction.Eval(context)[1])

    def _calc_variance(self, context, output):
        output.SetFromVector(self._prediction.Eval(context)[2])


class SampledGprQuerySystem(LeafSystem):
    """Generalizes DMP parameters to its query at a fixed period and holds the result.

    .. pydrake_system::

        name: SampledGprQuerySystem
        input_ports:
        - query
        - <span style="color:gray">enable</span>
        output_ports:
        - dmp_params
        - variance
        - param_variance

    The paper recomputes the movement every 0.03 s while the robot is pushed (Forte et al.
    2012, Sec. 3.3); this system does that with a periodic discrete update at
    t = offset + k * period. Ports as in :class:`GprQuerySystem`, plus ``enable`` (1,
    optional, unconnected = enabled): at a sample with ``enable <= 0.5`` the held value is
    kept, so a supervisor can freeze the plan.

    Discrete state, three groups, each copied to the output of the same name (no direct
    feedthrough): ``dmp_params`` (p), ``variance`` (1), ``param_variance`` (p). Their default
    is NaN ("not sampled yet"); an initialization event samples the query at Initialize
    (regardless of ``enable``), before the first step. A forced discrete update samples too.
    """

    def __init__(self, mpg: MPG, *, period: float = 0.03, offset: float = 0.0):
        super().__init__()
        self._mpg = _check_mpg(mpg, "SampledGprQuerySystem")
        if not _positive_finite(period):
            raise ValueError(f"SampledGprQuerySystem: period must be > 0, got {period!r}")
        if not (_positive_finite(offset) or _is_zero(offset)):
            raise ValueError(f"SampledGprQuerySystem: offset must be >= 0, got {offset!r}")
        self._period, self._offset = float(period), float(offset)
        p = mpg.param_size
        self._query_port = self.DeclareVectorInputPort("query", mpg.query_dim)
        self._enable_port = self.DeclareVectorInputPort("enable", 1)
        self._indices = (self.DeclareDiscreteState(BasicVector(np.full(p, np.nan))),
                         self.DeclareDiscreteState(BasicVector([np.nan])),
                         self.DeclareDiscreteState(BasicVector(np.full(p, np.nan))))
        params_index, variance_index, param_variance_index = self._indices
        self.DeclareStateOutputPort("dmp_params", params_index)
        self.DeclareStateOutputPort("variance", variance_index)
        self.DeclareStateOutputPort("param_variance", param_variance_index)
        self.DeclareInitializationDiscreteUpdateEvent(self._sample)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._period, offset_sec=self._offset, update=self._on_period)
        self.DeclareForcedDiscreteUpdateEvent(self._sample)

    @property
    def mpg(self) -> MPG:
        return self._mpg

    @property
    def period(self) -> float:
        return self._period

    @property
    def offset(self) -> float:
        return self._offset

    def _sample(self, context, discrete_state):
        mean, var, normalized = _predict(self._mpg, self._query_port.Eval(context), "SampledGprQuerySystem",
                                         context)
        params_index, variance_index, param_variance_index = self._indices
        discrete_state.get_mutable_vector(params_index).SetFromVector(mean)
        discrete_state.get_mutable_vector(variance_index).SetFromVector(normalized)
        discrete_state.get_mutable_vector(param_variance_index).SetFromVector(var)
        return EventStatus.Succeeded()

    def _on_period(self, context, discrete_state):
        port = self._enable_port
        if port.HasValue(context) and not port.Eval(context)[0] > 0.5:
            return EventStatus.DidNothing()
        return self._sample(context, discrete_state)
