"""Drake LeafSystems that query an MPG: continuously (cached) or sampled at a fixed period; the
sampled one can also switch between several MPGs (movement primitives) by an input port.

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
from drake_dmp.systems._ports import PortAccessors, eval_finite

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


class GprQuerySystem(PortAccessors, LeafSystem):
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
        value.set_value(_predict(self._mpg, eval_finite(self, self._query_port, context), "GprQuerySystem", context))

    def _calc_dmp_params(self, context, output):
        output.SetFromVector(self._prediction.Eval(context)[0])

    def _calc_param_variance(self, context, output):
        output.SetFromVector(self._prediction.Eval(context)[1])

    def _calc_variance(self, context, output):
        output.SetFromVector(self._prediction.Eval(context)[2])


class SampledGprQuerySystem(PortAccessors, LeafSystem):
    """Generalizes DMP parameters to its query at a fixed period and holds the result; with
    several MPGs, from the one a ``primitive`` input selects.

    .. pydrake_system::

        name: SampledGprQuerySystem
        input_ports:
        - query
        - <span style="color:gray">enable</span>
        - primitive
        output_ports:
        - dmp_params
        - variance
        - param_variance
        - query_used
        - active

    The paper recomputes the movement every 0.03 s while the robot is pushed (Forte et al.
    2012, Sec. 3.3); this system does that with a periodic discrete update at
    t = offset + k * period. Ports as in :class:`GprQuerySystem`, plus ``enable`` (1,
    optional, unconnected = enabled): at a sample with ``enable <= 0.5`` the held value is
    kept, so a supervisor can freeze the plan.

    One MPG (``mpg``) or several (``mpgs``, one per movement primitive, e.g. the two sides
    of an object in Sec. 3.3): with ``mpgs`` the input ``primitive`` (1, required) selects,
    at each sample, the MPG i = round(primitive) whose prediction is held, and the output
    ``active`` (1) is the i of the held parameters; without, neither port exists. All MPGs
    must have the same N, dof, query size and DMP constants (the DMP downstream is one).

    ``query_bounds`` (optional, one (lo, hi) box per MPG): the query is clamped to the box of
    the selected MPG first. Far from its data a GPR returns its prior mean, an average of all
    examples, and may even predict a negative duration; the clamped query gives the movement
    of the nearest demonstrated examples. ``query_used`` (m) is the query the held parameters
    were predicted at (the clamped one).

    Discrete state, one group per output of the same name (no direct feedthrough):
    ``dmp_params`` (p), ``variance`` (1, normalized), ``param_variance`` (p),
    ``query_used`` (m) and, with ``mpgs``, ``active`` (1). Their default is NaN ("not sampled
    yet"); an initialization event samples the query at Initialize (regardless of
    ``enable``), before the first step. A forced discrete update samples too. Every sample
    (initialization, periodic, forced) goes through one method, ``_sample``, and its MPG call
    through ``_predict``: the system keeps no timings, but a caller that wants the cost of the
    query loop can wrap those two on an instance (``drake_dmp.experiments.iiwa_switching``
    does).
    """

    def __init__(self, mpg: MPG | None = None, *, mpgs=None, period: float = 0.03, offset: float = 0.0,
                 query_bounds=None):
        super().__init__()
        who = "SampledGprQuerySystem"
        if (mpg is None) == (mpgs is None):
            raise ValueError(f"{who}: give exactly one of mpg and mpgs")
        self._switching = mpgs is not None
        models = list(mpgs) if self._switching else [mpg]
        if not models:
            raise ValueError(f"{who}: mpgs is empty")
        models = [_check_mpg(m, f"{who}: mpgs[{i}]" if self._switching else who)
                  for i, m in enumerate(models)]
        first = models[0]
        for i, m in enumerate(models[1:], start=1):
            if (m.n_basis, m.dof, m.query_dim, m.config) != (first.n_basis, first.dof, first.query_dim,
                                                              first.config):
                raise ValueError(f"{who}: mpgs[{i}] has n_basis={m.n_basis}, dof={m.dof}, "
                                 f"query_dim={m.query_dim}; mpgs[0] has {first.n_basis}, {first.dof}, "
                                 f"{first.query_dim} (and the DMP constants must match)")
        if not _positive_finite(period):
            raise ValueError(f"{who}: period must be > 0, got {period!r}")
        if not (_positive_finite(offset) or _is_zero(offset)):
            raise ValueError(f"{who}: offset must be >= 0, got {offset!r}")
        self._mpgs = models
        self._period, self._offset = float(period), float(offset)
        self._bounds = None if query_bounds is None else _check_bounds(query_bounds, models, who)
        p, m = first.param_size, first.query_dim
        self._query_port = self.DeclareVectorInputPort("query", m)
        self._enable_port = self.DeclareVectorInputPort("enable", 1)
        self._primitive_port = self.DeclareVectorInputPort("primitive", 1) if self._switching else None
        sizes = {"dmp_params": p, "variance": 1, "param_variance": p, "query_used": m}
        if self._switching:
            sizes["active"] = 1
        self._indices = {name: self.DeclareDiscreteState(BasicVector(np.full(n, np.nan)))
                         for name, n in sizes.items()}
        for name, index in self._indices.items():
            self.DeclareStateOutputPort(name, index)
        self.DeclareInitializationDiscreteUpdateEvent(self._on_initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._period, offset_sec=self._offset, update=self._on_period)
        self.DeclareForcedDiscreteUpdateEvent(self._on_forced)

    @property
    def mpg(self) -> MPG:
        """The MPG (with ``mpgs``: the first; they share N, dof and the DMP constants)."""
        return self._mpgs[0]

    @property
    def mpgs(self) -> list:
        """The MPGs, indexed by ``primitive`` (one without ``mpgs``)."""
        return list(self._mpgs)

    @property
    def period(self) -> float:
        return self._period

    @property
    def offset(self) -> float:
        return self._offset

    @property
    def query_bounds(self) -> list | None:
        """The (lo, hi) box of each MPG's queries, or None (no clamping)."""
        return None if self._bounds is None else [(lo.copy(), hi.copy()) for lo, hi in self._bounds]

    def _selected(self, context) -> int:
        if not self._switching:
            return 0
        value = float(eval_finite(self, self._primitive_port, context)[0])
        index = round(value)
        if not 0 <= index < len(self._mpgs):
            raise ValueError(f"SampledGprQuerySystem: input 'primitive' at t = {context.get_time():g} s is "
                             f"{value!r}; it selects one of {len(self._mpgs)} MPGs (0 .. {len(self._mpgs) - 1})")
        return int(index)

    def _predict(self, index: int, q, context):
        """(mean, var, normalized) of MPG ``index`` at ``q``: the one GPR call of a sample."""
        return _predict(self._mpgs[index], q, "SampledGprQuerySystem", context)

    def _sample(self, context, discrete_state):
        index = self._selected(context)
        q = eval_finite(self, self._query_port, context)
        if self._bounds is not None:
            lo, hi = self._bounds[index]
            q = np.minimum(np.maximum(q, lo), hi)
        mean, var, normalized = self._predict(index, q, context)
        groups = self._indices
        discrete_state.get_mutable_vector(groups["dmp_params"]).SetFromVector(mean)
        discrete_state.get_mutable_vector(groups["variance"]).SetFromVector(normalized)
        discrete_state.get_mutable_vector(groups["param_variance"]).SetFromVector(var)
        discrete_state.get_mutable_vector(groups["query_used"]).SetFromVector(q)
        if self._switching:
            discrete_state.get_mutable_vector(groups["active"]).SetFromVector([float(index)])
        return EventStatus.Succeeded()

    def _on_initialize(self, context, discrete_state):
        return self._sample(context, discrete_state)

    def _on_forced(self, context, discrete_state):
        return self._sample(context, discrete_state)

    def _on_period(self, context, discrete_state):
        port = self._enable_port
        if port.HasValue(context) and not eval_finite(self, port, context)[0] > 0.5:
            return EventStatus.DidNothing()
        return self._sample(context, discrete_state)


def _check_bounds(query_bounds, mpgs, who) -> list:
    bounds = list(query_bounds)
    if len(bounds) != len(mpgs):
        raise ValueError(f"{who}: query_bounds must have one (lo, hi) per MPG ({len(mpgs)}), got {len(bounds)}")
    out = []
    for i, (box, mpg) in enumerate(zip(bounds, mpgs)):
        try:
            lo, hi = (np.asarray(v, dtype=float).reshape(-1) for v in box)
        except (TypeError, ValueError):
            raise ValueError(f"{who}: query_bounds[{i}] must be a pair (lo, hi), got {box!r}") from None
        m = mpg.query_dim
        if lo.shape != (m,) or hi.shape != (m,) or np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
            raise ValueError(f"{who}: query_bounds[{i}] must be two vectors of {m} numbers (not NaN), "
                             f"got {lo}, {hi}")
        if np.any(lo > hi):
            raise ValueError(f"{who}: query_bounds[{i}] has lo > hi: {lo} > {hi}")
        out.append((lo, hi))
    return out
