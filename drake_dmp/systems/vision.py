"""A stereo-vision model: a smooth systematic error field, noise, dropouts and outliers.

The paper (Forte et al. 2012, Sec. 3.2) estimates the object position with active stereo
vision at camera rate (30 Hz) and reports a systematic error of 1.8 cm on average. This module
models that sensor:

* :class:`SystematicVisionError` -- pure numpy, no Drake. A smooth, deterministic,
  position-dependent error field ``e(p_WO)``, so scenarios can compute "what vision would say"
  for training data without building a diagram.
* :class:`NoisyVision` -- a LeafSystem sampling ``p_WO_true + e(p_WO_true) + noise`` at the
  camera period, with dropouts and outliers, and an outlier gate. Its randomness comes in
  through input ports (``noise``, ``uniform``) fed by Drake's ``RandomSource``; no Calc draws
  random numbers.
* :class:`BodyPositionExtractor` -- takes a body's position out of the plant's ``body_poses``.
* :func:`add_noisy_vision` wires NoisyVision with its two RandomSources (and, with
  :class:`VisionFaults`, a :class:`~drake_dmp.systems.supervision.VisionFaultSchedule` that
  forces dropped and outlier frames); :func:`seed_vision_noise` seeds them deterministically in
  a Context.
"""

import copy
import dataclasses

import numpy as np
from pydrake.common import RandomDistribution, RandomGenerator
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem, OutputPort
from pydrake.systems.primitives import RandomSource

from drake_dmp.systems._ports import PortAccessors, eval_finite
from drake_dmp.systems.supervision import VisionFaultSchedule

__all__ = [
    "VisionConfig",
    "VisionFaults",
    "SystematicVisionError",
    "NoisyVision",
    "BodyPositionExtractor",
    "add_noisy_vision",
    "seed_vision_noise",
]


@dataclasses.dataclass
class VisionConfig:
    """Parameters of the vision model. Lengths in metres, times in seconds.

    The default workspace is the paper's 30 x 30 x 10 cm vision workspace (Sec. 3.2), centred
    on the HOAP-3 training box of Sec. 3.1 (x 0.13, y -0.13, z 0.14 in the robot frame).
    """

    # Camera period (the paper's real time is camera rate, 30 Hz).
    period: float = 1.0 / 30.0
    # Mean of |e(p)| over the workspace box (the paper measured 1.8 cm).
    bias_mean_magnitude: float = 0.018
    # Spatial length scale of the error field (random Fourier features of an SE kernel).
    bias_length_scale: float = 0.15
    # Seed of the error field's parameters, drawn once at construction.
    bias_seed: int = 0
    # Number of Fourier features in the error field.
    bias_num_features: int = 8
    # Per-axis standard deviation of the white measurement noise.
    noise_std: float = 0.002
    # Probability that a frame is dropped (no detection).
    dropout_probability: float = 0.0
    # Probability that a frame carries an outlier of outlier_magnitude.
    outlier_probability: float = 0.0
    outlier_magnitude: float = 0.2
    # Box over which the error field is calibrated: centre and half extents.
    workspace_center: list[float] = dataclasses.field(
        default_factory=lambda: [0.13, -0.13, 0.14])
    workspace_half_extent: list[float] = dataclasses.field(
        default_factory=lambda: [0.15, 0.15, 0.05])
    # Reject a frame whose jump from the last valid estimate exceeds outlier_gate.
    reject_outliers: bool = True
    outlier_gate: float = 0.1
    # After this many consecutive gate rejections the next frame is accepted anyway
    # (re-acquisition, so that a real fast motion of the object is not rejected forever).
    max_consecutive_rejections: int = 3


@dataclasses.dataclass
class VisionFaults:
    """Scheduled faults of a NoisyVision (see :func:`add_noisy_vision`): periodic frame k is
    taken at t = k * period (k >= 1; frame 0 follows the acquisition frame at t = 0).

    A scheduled frame forces the vision's draw below its probability, so the frame is dropped
    only if ``VisionConfig.dropout_probability > 0`` and gets an outlier only if
    ``VisionConfig.outlier_probability > 0`` (a tiny probability adds no random faults).
    """

    dropped_frames: list[int] = dataclasses.field(default_factory=list)
    """Frames that are dropped (no detection: the estimate is held)."""
    outlier_frames: list[int] = dataclasses.field(default_factory=list)
    """Frames that carry an outlier of ``VisionConfig.outlier_magnitude``."""


def _as_vec3(value, name: str) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"VisionConfig.{name} must be 3 finite numbers, got {value!r}")
    return v


def _validate_config(config: VisionConfig) -> None:
    if not isinstance(config, VisionConfig):
        raise ValueError(f"expected a VisionConfig, got {type(config).__name__}")

    def positive(name):
        value = getattr(config, name)
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"VisionConfig.{name} must be > 0, got {value!r}")

    def nonnegative(name):
        value = getattr(config, name)
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"VisionConfig.{name} must be >= 0, got {value!r}")

    def probability(name):
        value = getattr(config, name)
        if not (np.isfinite(value) and 0.0 <= value <= 1.0):
            raise ValueError(f"VisionConfig.{name} must be in [0, 1], got {value!r}")

    positive("period")
    positive("bias_length_scale")
    positive("outlier_gate")
    nonnegative("bias_mean_magnitude")
    nonnegative("noise_std")
    nonnegative("outlier_magnitude")
    probability("dropout_probability")
    probability("outlier_probability")
    if int(config.bias_num_features) != config.bias_num_features or config.bias_num_features < 1:
        raise ValueError("VisionConfig.bias_num_features must be an integer >= 1, "
                         f"got {config.bias_num_features!r}")
    if (int(config.max_consecutive_rejections) != config.max_consecutive_rejections
            or config.max_consecutive_rejections < 0):
        raise ValueError("VisionConfig.max_consecutive_rejections must be an integer >= 0, "
                         f"got {config.max_consecutive_rejections!r}")
    _as_vec3(config.workspace_center, "workspace_center")
    half = _as_vec3(config.workspace_half_extent, "workspace_half_extent")
    if np.any(half <= 0):
        raise ValueError("VisionConfig.workspace_half_extent must be > 0 on every axis, "
                         f"got {config.workspace_half_extent!r}")


class SystematicVisionError:
    """A smooth, deterministic position-dependent error field e(p_WO) (pure numpy).

    e(p) = sum_k a_k cos(w_k . p + phi_k), with K random Fourier features of a squared
    exponential kernel of length scale l: w_k ~ N(0, I / l^2), phi_k ~ U(0, 2 pi),
    a_k ~ N(0, I). The amplitudes are then scaled so that the mean of |e| over a fixed
    21 x 21 x 21 grid of the workspace box equals ``mean_magnitude``. All parameters are drawn
    once, at construction, from ``numpy.random.default_rng(seed)``.

    The Jacobian is de/dp = -sum_k a_k w_k^T sin(w_k . p + phi_k), so
    |e(p) - e(q)| <= L |p - q| with L = sum_k |a_k| |w_k| (:meth:`lipschitz_bound`).
    """

    _CALIBRATION_POINTS_PER_AXIS = 21

    def __init__(self, *, mean_magnitude: float, length_scale: float, seed: int,
                 workspace_center, workspace_half_extent, num_features: int = 8):
        if not (np.isfinite(mean_magnitude) and mean_magnitude >= 0):
            raise ValueError(f"mean_magnitude must be >= 0, got {mean_magnitude!r}")
        if not (np.isfinite(length_scale) and length_scale > 0):
            raise ValueError(f"length_scale must be > 0, got {length_scale!r}")
        if int(num_features) != num_features or num_features < 1:
            raise ValueError(f"num_features must be an integer >= 1, got {num_features!r}")
        center = _as_vec3(workspace_center, "workspace_center")
        half = _as_vec3(workspace_half_extent, "workspace_half_extent")
        if np.any(half <= 0):
            raise ValueError(f"workspace_half_extent must be > 0, got {workspace_half_extent!r}")
        rng = np.random.default_rng(int(seed))
        k = int(num_features)
        self._frequencies = rng.normal(size=(k, 3)) / length_scale  # (K, 3), rad/m
        self._phases = rng.uniform(0.0, 2.0 * np.pi, size=k)  # (K,)
        amplitudes = rng.normal(size=(k, 3))  # (K, 3), rows a_k
        self._workspace_center = center
        self._workspace_half_extent = half
        self._amplitudes = amplitudes
        raw_mean = np.mean(np.linalg.norm(self(self.calibration_grid()), axis=-1))
        scale = 0.0 if mean_magnitude == 0 else mean_magnitude / raw_mean
        self._amplitudes = amplitudes * scale
        self._mean_magnitude = float(mean_magnitude)

    @classmethod
    def from_config(cls, config: VisionConfig) -> "SystematicVisionError":
        _validate_config(config)
        return cls(mean_magnitude=config.bias_mean_magnitude,
                   length_scale=config.bias_length_scale,
                   seed=config.bias_seed,
                   workspace_center=config.workspace_center,
                   workspace_half_extent=config.workspace_half_extent,
                   num_features=config.bias_num_features)

    def calibration_grid(self) -> np.ndarray:
        """The fixed grid (N, 3) of the workspace box used to calibrate the magnitude."""
        n = self._CALIBRATION_POINTS_PER_AXIS
        axes = [np.linspace(c - h, c + h, n)
                for c, h in zip(self._workspace_center, self._workspace_half_extent)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)

    def __call__(self, p_WO) -> np.ndarray:
        """e(p_WO) for p_WO of shape (..., 3); returns the same shape."""
        p = np.asarray(p_WO, dtype=float)
        if p.shape[-1:] != (3,):
            raise ValueError(f"p_WO must have shape (..., 3), got {p.shape}")
        return np.cos(p @ self._frequencies.T + self._phases) @ self._amplitudes

    def jacobian(self, p_WO) -> np.ndarray:
        """de/dp at p_WO (..., 3); returns (..., 3, 3)."""
        p = np.asarray(p_WO, dtype=float)
        s = -np.sin(p @ self._frequencies.T + self._phases)  # (..., K)
        return np.einsum("...k,ki,kj->...ij", s, self._amplitudes, self._frequencies)

    def estimate(self, p_WO_true) -> np.ndarray:
        """The noise-free vision estimate p_WO_true + e(p_WO_true), shape (..., 3)."""
        p = np.asarray(p_WO_true, dtype=float)
        return p + self(p)

    def lipschitz_bound(self) -> float:
        """L = sum_k |a_k| |w_k| >= sup_p ||de/dp||_2."""
        return float(np.sum(np.linalg.norm(self._amplitudes, axis=1)
                            * np.linalg.norm(self._frequencies, axis=1)))

    @property
    def mean_magnitude(self) -> float:
        return self._mean_magnitude

    @property
    def workspace_center(self) -> np.ndarray:
        return self._workspace_center.copy()

    @property
    def workspace_half_extent(self) -> np.ndarray:
        return self._workspace_half_extent.copy()


class NoisyVision(PortAccessors, LeafSystem):
    """Samples a noisy, biased, gated estimate of an object position at the camera period.

    .. pydrake_system::

        name: NoisyVision
        input_ports:
        - p_WO_true
        - noise
        - uniform
        output_ports:
        - p_WO_estimated
        - valid
        - sample_count

    Inputs: ``p_WO_true`` (3, m), ``noise`` (3, standard normal samples), ``uniform``
    (2, U(0, 1) samples: [0] draws the dropout, [1] the outlier). Feed the random ones with
    RandomSource at the same period (see :func:`add_noisy_vision`). Non-finite values: a
    non-finite ``p_WO_true`` (the object not seen) is a dropped frame, also at t = 0 (the
    held estimate is then the default); a non-finite ``noise`` or ``uniform`` (a broken
    random source) is a ``NonFiniteInputError`` naming the port, the entry and the time.

    Discrete state, three groups, each copied to the output of the same name (no direct
    feedthrough):

    * ``p_WO_estimated`` (3): the last valid estimate (held while frames are invalid),
    * ``valid`` (1): 1 if the latest frame was accepted, else 0,
    * ``counters`` (2): [sample_count, consecutive_rejections]; output ``sample_count`` is
      the number of periodic frames taken so far.

    Each periodic frame (at t = k * period, k >= 0):
    ``measured = p_true + e(p_true) + noise_std * noise``; if ``uniform[1] <
    outlier_probability`` an outlier ``outlier_magnitude * noise / |noise|`` is added.
    If ``uniform[0] < dropout_probability`` the frame is dropped (valid = 0, hold). Else if
    ``reject_outliers`` and ``|measured - p_WO_estimated| > outlier_gate`` the frame is
    rejected (valid = 0, hold), unless ``max_consecutive_rejections`` frames in a row were
    already rejected, in which case it is accepted (re-acquisition). Else it is accepted.

    An initialization event takes a first frame at t = 0 so an estimate exists before the
    first step; that acquisition frame is always accepted (no dropout, outlier or gate) and
    is not counted in ``sample_count``. The periodic frame at t = 0 then follows it. The
    default held estimate (before that frame) is the noise-free estimate of the workspace
    centre; :meth:`set_estimate` sets another one in a context (what systems that read the
    estimate during initialization see).
    """

    def __init__(self, config: VisionConfig = None):
        super().__init__()
        config = VisionConfig() if config is None else config
        _validate_config(config)
        self._config = copy.deepcopy(config)
        self._error = SystematicVisionError.from_config(config)

        self._p_WO_true_port = self.DeclareVectorInputPort("p_WO_true", 3)
        self._noise_port = self.DeclareVectorInputPort("noise", 3)
        self._uniform_port = self.DeclareVectorInputPort("uniform", 2)

        center = np.asarray(config.workspace_center, dtype=float)
        self._estimate_index = self.DeclareDiscreteState(BasicVector(center + self._error(center)))
        self._valid_index = self.DeclareDiscreteState(BasicVector([0.0]))
        self._counters_index = self.DeclareDiscreteState(BasicVector([0.0, 0.0]))

        self.DeclareStateOutputPort("p_WO_estimated", self._estimate_index)
        self.DeclareStateOutputPort("valid", self._valid_index)
        self._sample_count_port = self.DeclareVectorOutputPort(
            "sample_count", 1, self._calc_sample_count,
            prerequisites_of_calc={self.discrete_state_ticket(self._counters_index)})

        self.DeclareInitializationDiscreteUpdateEvent(update=self._acquire)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=config.period, offset_sec=0.0, update=self._take_frame)
        self.DeclareForcedDiscreteUpdateEvent(self._take_frame)
        # Wiring recorded by add_noisy_vision (fixed when the diagram is built, not state).
        self._random_sources = ()
        self._default_seed = None
        self._fault_schedule = None

    @property
    def config(self) -> VisionConfig:
        return copy.deepcopy(self._config)

    @property
    def random_sources(self) -> tuple:
        """The (Gaussian ``noise``, uniform) RandomSources :func:`add_noisy_vision` wired to this
        system; empty if it was not built by add_noisy_vision."""
        return self._random_sources

    @property
    def fault_schedule(self):
        """The VisionFaultSchedule between the uniform source and the ``uniform`` input (its
        output ``uniform`` is what this system reads), or None without faults."""
        return self._fault_schedule

    def set_estimate(self, context, p_WO) -> None:
        """Sets the held estimate ``p_WO_estimated`` (3, m) in this system's ``context``.

        Use it before ``Simulator.Initialize`` to set what downstream systems read before the
        acquisition frame (e.g. the query of a GPR evaluated during initialization); the
        acquisition frame at t = 0 then replaces it with a measurement.
        """
        self.ValidateContext(context)
        p = np.asarray(p_WO, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"NoisyVision.set_estimate: p_WO must be 3 finite numbers, got {p_WO!r}")
        context.SetDiscreteState(int(self._estimate_index), p)

    @property
    def systematic_error(self) -> SystematicVisionError:
        return self._error

    def _measure(self, context) -> tuple[np.ndarray, np.ndarray]:
        p_true = self._p_WO_true_port.Eval(context)
        noise = eval_finite(self, self._noise_port, context)
        measured = p_true + self._error(p_true) + self._config.noise_std * noise
        return measured, noise

    def _acquire(self, context, discrete_state):
        measured, _ = self._measure(context)
        if not np.all(np.isfinite(measured)):
            # No object seen at t = 0 (a non-finite p_WO_true): a dropped frame; the held
            # estimate stays the default (or the one set_estimate gave).
            discrete_state.get_mutable_vector(self._valid_index).SetFromVector([0.0])
            discrete_state.get_mutable_vector(self._counters_index).SetFromVector([0.0, 0.0])
            return
        discrete_state.get_mutable_vector(self._estimate_index).SetFromVector(measured)
        discrete_state.get_mutable_vector(self._valid_index).SetFromVector([1.0])
        discrete_state.get_mutable_vector(self._counters_index).SetFromVector([0.0, 0.0])

    def _take_frame(self, context, discrete_state):
        cfg = self._config
        measured, noise = self._measure(context)
        uniform = eval_finite(self, self._uniform_port, context)
        if uniform[1] < cfg.outlier_probability:
            norm = np.linalg.norm(noise)
            direction = noise / norm if norm > 1e-12 else np.array([1.0, 0.0, 0.0])
            measured = measured + cfg.outlier_magnitude * direction

        estimate = context.get_discrete_state(self._estimate_index).CopyToVector()
        sample_count, rejections = context.get_discrete_state(self._counters_index).CopyToVector()
        if uniform[0] < cfg.dropout_probability or not np.all(np.isfinite(measured)):
            # A dropped frame, or a non-finite measurement (no object seen): hold the estimate.
            valid = 0.0
        elif (cfg.reject_outliers
              and np.linalg.norm(measured - estimate) > cfg.outlier_gate
              and rejections < cfg.max_consecutive_rejections):
            valid = 0.0
            rejections += 1.0
        else:
            valid = 1.0
            rejections = 0.0
            estimate = measured
        discrete_state.get_mutable_vector(self._estimate_index).SetFromVector(estimate)
        discrete_state.get_mutable_vector(self._valid_index).SetFromVector([valid])
        discrete_state.get_mutable_vector(self._counters_index).SetFromVector(
            [sample_count + 1.0, rejections])

    def _calc_sample_count(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._counters_index).value()[:1])


class BodyPositionExtractor(PortAccessors, LeafSystem):
    """Extracts the position p_WB of one body's origin from the plant's body poses.

    .. pydrake_system::

        name: BodyPositionExtractor
        input_ports:
        - body_poses
        output_ports:
        - p_WB

    Connect ``body_poses`` to ``plant.get_body_poses_output_port()``.
    """

    def __init__(self, plant, body):
        super().__init__()
        if isinstance(body, str):
            body = plant.GetBodyByName(body)
        self._body_index = int(body.index())
        self._body_name = body.name()
        self._poses_port = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        self.DeclareVectorOutputPort(
            "p_WB", 3, self._calc_p_WB,
            prerequisites_of_calc={self._poses_port.ticket()})

    def _calc_p_WB(self, context, output):
        poses = self._poses_port.Eval(context)
        output.SetFromVector(poses[self._body_index].translation())



def add_noisy_vision(builder: DiagramBuilder, *, config: VisionConfig, seed: int,
                     p_WO_true_port: OutputPort, name: str = "noisy_vision",
                     faults: VisionFaults | None = None) -> NoisyVision:
    """Adds a NoisyVision and its two RandomSources, and connects them.

    The sources are a 3-output kGaussian (``noise``, named ``<name>_noise_source``) and a
    2-output kUniform (``uniform``, ``<name>_uniform_source``) RandomSource, both with
    ``sampling_interval_sec = config.period``, so each periodic frame reads fresh samples
    (Drake applies the sources' unrestricted updates before the vision's discrete update at
    the same time). ``p_WO_true_port`` is connected to ``p_WO_true``.

    ``faults``: a :class:`~drake_dmp.systems.supervision.VisionFaultSchedule` (named
    ``<name>_faults``, :attr:`NoisyVision.fault_schedule`) sits between the uniform source and
    the vision's ``uniform`` input and forces the scheduled dropped and outlier frames; the
    random faults of ``config`` combine with them. The noise is the same as without faults
    (same sources, same seeding).

    Drake's RandomSource takes its seed from the Context: a default Context uses a
    per-instance seed that depends on how many sources the process has created. To make
    "same seed, same run" hold, call :func:`seed_vision_noise` on the root Context (before
    ``Simulator.Initialize``); it seeds both sources from ``seed``. Alternatively
    ``diagram.SetRandomContext(context, RandomGenerator(s))`` seeds every random system.
    """
    if faults is not None and not isinstance(faults, VisionFaults):
        raise ValueError(f"add_noisy_vision: faults must be a VisionFaults or None, got {type(faults).__name__}")
    vision = builder.AddNamedSystem(name, NoisyVision(config))
    noise = builder.AddNamedSystem(
        f"{name}_noise_source",
        RandomSource(RandomDistribution.kGaussian, 3, sampling_interval_sec=config.period))
    uniform = builder.AddNamedSystem(
        f"{name}_uniform_source",
        RandomSource(RandomDistribution.kUniform, 2, sampling_interval_sec=config.period))
    builder.Connect(noise.get_output_port(0), vision.GetInputPort("noise"))
    builder.Connect(p_WO_true_port, vision.GetInputPort("p_WO_true"))
    uniform_port = uniform.get_output_port(0)
    if faults is not None:
        schedule = builder.AddNamedSystem(f"{name}_faults", VisionFaultSchedule(
            period=config.period, dropped_frames=faults.dropped_frames, outlier_frames=faults.outlier_frames))
        builder.Connect(uniform_port, schedule.GetInputPort("uniform_in"))
        uniform_port = schedule.GetOutputPort("uniform")
        vision._fault_schedule = schedule
    builder.Connect(uniform_port, vision.GetInputPort("uniform"))
    vision._random_sources = (noise, uniform)
    vision._default_seed = int(seed)
    return vision


def seed_vision_noise(vision: NoisyVision, root_context, *, seed: int | None = None) -> None:
    """Seeds the RandomSources that :func:`add_noisy_vision` wired to ``vision``.

    ``root_context`` is the Context of the root diagram; ``seed`` defaults to the one given to
    add_noisy_vision. The Gaussian and uniform sources get their seeds from one
    ``RandomGenerator(seed)``, in that order, so the result depends only on ``seed``.
    """
    sources = vision.random_sources
    if not sources:
        raise ValueError("this NoisyVision was not built by add_noisy_vision; "
                         "seed its noise sources yourself")
    generator = RandomGenerator(int(vision._default_seed if seed is None else seed))
    for source in sources:
        source.SetRandomContext(source.GetMyMutableContextFromRoot(root_context), generator)
