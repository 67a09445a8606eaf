"""Shared helpers for the benchmarks in bench/: timing, environment header, tables, JSON.

Benchmarks print numbers; they never assert speed (see docs/ARCHITECTURE.md). Import from a
benchmark script living in bench/ with ``from _common import ...`` (the script's folder is on
sys.path when it is run as ``python bench/<name>.py``).

Timing model (:func:`time_per_call`): each call is timed on its own with
``time.perf_counter_ns`` around it, after a warm-up, with the garbage collector disabled (as
``timeit`` does), and the argument changes every call (taken from a pre-generated array) so
that no cache can serve a repeated input. The result is the distribution of per-call times;
we report the median and the 99th percentile. The cost of the two clock reads themselves is
measured by :func:`timer_overhead_ns` and reported, not subtracted. :func:`time_interleaved`
times several callables in rotating rounds, so that on a shared machine they see the same load
and their ratios stay meaningful.

Also here: the environment header (machine, versions, BLAS configuration), markdown tables,
JSON output, and synthetic trajectory databases at the paper's sizes.
"""

from __future__ import annotations

import gc
import json
import os
import platform
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

# Run from a checkout without installing: make the repository's drake_dmp importable.
REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

__all__ = [
    "Timing", "time_per_call", "time_interleaved", "time_once", "timer_overhead_ns", "environment_info",
    "print_header", "markdown_table", "write_json", "fmt", "SAMPLE_RATE_HZ",
    "hoap3_like_database", "arm7_like_database", "interior_queries",
]


# ----------------------------------------------------------------------------------------------
# timing


@dataclass(frozen=True)
class Timing:
    """Per-call wall-clock statistics, in nanoseconds."""

    n: int
    median_ns: float
    p99_ns: float
    min_ns: float
    mean_ns: float
    max_ns: float
    block_medians_ns: tuple = ()

    @classmethod
    def from_samples(cls, samples_ns: np.ndarray) -> "Timing":
        s = np.asarray(samples_ns, dtype=np.float64)
        return cls(n=int(s.size), median_ns=float(np.median(s)), p99_ns=float(np.percentile(s, 99)),
                   min_ns=float(s.min()), mean_ns=float(s.mean()), max_ns=float(s.max()))

    @property
    def median_us(self) -> float:
        return self.median_ns / 1e3

    @property
    def p99_us(self) -> float:
        return self.p99_ns / 1e3

    @property
    def median_ms(self) -> float:
        return self.median_ns / 1e6

    @property
    def p99_ms(self) -> float:
        return self.p99_ns / 1e6

    def to_dict(self) -> dict:
        d = asdict(self)
        d["block_medians_ns"] = list(self.block_medians_ns)
        d.update(median_us=self.median_us, p99_us=self.p99_us)
        return d


def _run_samples(fn: Callable, args: Sequence, n: int, offset: int, disable_gc: bool) -> np.ndarray:
    n_args = len(args)
    samples = np.empty(n, dtype=np.int64)
    clock = time.perf_counter_ns
    gc_was_enabled = gc.isenabled()
    if disable_gc:
        gc.disable()
    try:
        for i in range(n):
            a = args[(offset + i) % n_args]
            t0 = clock()
            fn(a)
            samples[i] = clock() - t0
    finally:
        if disable_gc and gc_was_enabled:
            gc.enable()
    return samples


def time_per_call(fn: Callable, args: Sequence, *, repeats: int, warmup: int = 100,
                  disable_gc: bool = True) -> Timing:
    """Time ``fn(args[i % len(args)])`` call by call.

    Args:
        fn: the callable, taking one positional argument.
        args: pre-generated arguments (e.g. an (k, m) array of queries); cycled through.
        repeats: timed calls.
        warmup: untimed calls first (caches, lazy initialization, branch predictors).
        disable_gc: switch the cyclic garbage collector off while timing (like timeit).
    """
    if len(args) == 0:
        raise ValueError("time_per_call needs at least one argument")
    for i in range(warmup):
        fn(args[i % len(args)])
    return Timing.from_samples(_run_samples(fn, args, repeats, warmup, disable_gc))


def time_interleaved(cases: dict, *, blocks: int = 5, disable_gc: bool = True) -> dict:
    """Time several callables in interleaved blocks, so that they see the same machine load.

    ``cases`` maps a name to ``(fn, args, repeats, warmup)``. Every case is warmed up, then
    each of ``blocks`` rounds runs ``repeats / blocks`` timed calls of every case in turn (the
    order rotates from round to round), continuing through ``args`` so that no argument repeats
    early. On a shared machine a burst of load then hits all cases alike, and ratios between
    them stay meaningful. Returns name -> :class:`Timing` of the pooled samples, with the
    per-block medians in ``Timing.block_medians_ns``.
    """
    names = list(cases)
    pos = {}
    for name in names:
        fn, args, repeats, warmup = cases[name]
        if len(args) == 0:
            raise ValueError(f"time_interleaved: case {name!r} has no arguments")
        for i in range(warmup):
            fn(args[i % len(args)])
        pos[name] = warmup
    pooled = {name: [] for name in names}
    for b in range(blocks):
        order = names[b % len(names):] + names[:b % len(names)]
        for name in order:
            fn, args, repeats, _ = cases[name]
            n = repeats // blocks + (1 if b < repeats % blocks else 0)
            if n == 0:
                continue
            pooled[name].append(_run_samples(fn, args, n, pos[name], disable_gc))
            pos[name] += n
    out = {}
    for name in names:
        t = Timing.from_samples(np.concatenate(pooled[name]))
        object.__setattr__(t, "block_medians_ns", tuple(float(np.median(x)) for x in pooled[name]))
        out[name] = t
    return out


def loadavg() -> list[float] | None:
    """The 1, 5 and 15 minute load averages, rounded to 0.01 (None where the OS has none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def blas_limited(threads: int | None):
    """A context limiting BLAS to ``threads`` threads for a benchmark run (the scripts'
    ``--blas-threads``); None or 0 leaves BLAS as configured."""
    import contextlib

    from threadpoolctl import threadpool_limits
    if not threads:
        return contextlib.nullcontext()
    return threadpool_limits(limits=int(threads), user_api="blas")


def time_once(fn: Callable, *args, **kwargs):
    """(result, seconds) of one call, for long operations such as fitting."""
    t0 = time.perf_counter()
    result = fn(*args, **kwargs)
    return result, time.perf_counter() - t0


def timer_overhead_ns(repeats: int = 100_000) -> float:
    """Median cost of the timing harness around a no-op call (clock reads + call), in ns."""
    def noop(_):
        return None
    return time_per_call(noop, [None], repeats=repeats, warmup=1000).median_ns


# ----------------------------------------------------------------------------------------------
# environment


def _blas_lines() -> list[str]:
    import numpy  # noqa: F401  (load the BLAS before asking threadpoolctl)
    try:
        import scipy.linalg  # noqa: F401
    except ImportError:
        pass
    try:
        import threadpoolctl
    except ImportError:
        threadpoolctl = None
    if threadpoolctl is not None:
        lines = []
        for info in threadpoolctl.threadpool_info():
            path = info.get("filepath", "")
            owner = next((name for name in ("numpy", "scipy", "sklearn", "pydrake")
                          if f"{name}.libs" in path or f"/{name}/" in path), "?")
            lines.append(
                f"{info.get('user_api')} ({owner}): {info.get('internal_api')} {info.get('version')} "
                f"arch={info.get('architecture')} threads={info.get('num_threads')} "
                f"({Path(info.get('filepath', '?')).name})")
        if lines:
            return lines
    try:
        cfg = np.show_config(mode="dicts")
        blas = cfg["Build Dependencies"]["blas"]
        return [f"blas: {blas.get('name')} {blas.get('version')} (np.show_config)"]
    except Exception as err:  # pragma: no cover - depends on the numpy build
        return [f"blas: unknown ({err})"]


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def environment_info() -> dict:
    """Machine, Python, library versions and the BLAS configuration (for headers and JSON)."""
    import scipy
    info = {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpu": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "blas": _blas_lines(),
        "env": {k: os.environ[k] for k in ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS",
                                           "OMP_NUM_THREADS", "MKL_NUM_THREADS")
                if k in os.environ},
    }
    try:
        import sklearn
        info["sklearn"] = sklearn.__version__
    except ImportError:
        pass
    try:
        from importlib.metadata import PackageNotFoundError, version
        info["drake"] = version("drake")
    except (ImportError, PackageNotFoundError):
        pass
    return info


def print_header(title: str, info: dict, extra: dict | None = None) -> None:
    print(f"# {title}")
    print()
    print(f"- machine: {info['cpu']}, {info['cpu_count']} cores, {info['platform']}")
    versions = ", ".join(f"{k} {info[k]}" for k in ("python", "numpy", "scipy", "sklearn", "drake")
                         if k in info)
    print(f"- versions: {versions}")
    for line in info["blas"]:
        print(f"- {line}")
    env = info["env"]
    print(f"- BLAS env: {', '.join(f'{k}={v}' for k, v in env.items()) if env else '(none set)'}")
    for k, v in (extra or {}).items():
        print(f"- {k}: {v}")
    print()
    sys.stdout.flush()


# ----------------------------------------------------------------------------------------------
# output


def fmt(value, digits: int = 3) -> str:
    """Compact number formatting for tables: 3 significant digits, no scientific notation < 1e6."""
    if value is None:
        return "-"
    if isinstance(value, str):
        return value
    v = float(value)
    if not np.isfinite(v):
        return str(v)
    if v == 0:
        return "0"
    a = abs(v)
    if a >= 1e6 or a < 1e-3:
        return f"{v:.{digits - 1}e}"
    decimals = max(0, digits - 1 - int(np.floor(np.log10(a))))
    return f"{v:.{decimals}f}"


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence]) -> str:
    """A GitHub markdown table; cells are formatted with :func:`fmt` unless already strings."""
    cells = [[fmt(c) if not isinstance(c, str) else c for c in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h)
              for i, h in enumerate(headers)]
    def line(items):
        return "| " + " | ".join(s.rjust(w) for s, w in zip(items, widths)) + " |"
    out = [line(headers), "|" + "|".join("-" * (w + 1) + ":" for w in widths) + "|"]
    out += [line(r) for r in cells]
    return "\n".join(out)


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, Timing):
        return obj.to_dict()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    return obj


def write_json(path, payload: dict) -> Path:
    """Write JSON (creating the folder); numpy values and Timings are converted."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(_jsonable(payload), indent=2) + "\n")
    os.replace(tmp, path)
    return path


# ----------------------------------------------------------------------------------------------
# synthetic databases at the paper's sizes (Forte et al. 2012)

SAMPLE_RATE_HZ = 500.0


def _unit_grid(shape) -> np.ndarray:
    """Grid points of the given shape in [-1, 1]^d, (prod(shape), d), C order."""
    axes = [np.linspace(-1.0, 1.0, k) for k in shape]
    return np.stack([a.ravel() for a in np.meshgrid(*axes, indexing="ij")], axis=1)


def _sample_times(duration: float, rate_hz: float = SAMPLE_RATE_HZ) -> np.ndarray:
    n = int(round(duration * rate_hz)) + 1
    return np.linspace(0.0, duration, n)  # endpoint exactly at the duration, ~rate_hz


def hoap3_like_database(*, rate_hz: float = SAMPLE_RATE_HZ):
    """75 examples x 4 DOF, query dim 3, like the HOAP-3 reaching simulation.

    Queries: reach targets p_WT on a 3 x 5 x 5 grid (x in [0.10, 0.20], y in [-0.10, 0.10],
    z in [0.00, 0.20] m). Every reach starts at the same joint configuration; the goal joint
    angles are a smooth nonlinear function of the target (an IK-like map), the duration a
    smooth function in [1, 2] s. Minimum-jerk joint-space trajectories sampled at ~500 Hz,
    with their analytic velocities and accelerations.
    """
    import drake_dmp as dd
    u = _unit_grid((3, 5, 5))
    lo, hi = np.array([0.10, -0.10, 0.00]), np.array([0.20, 0.10, 0.20])
    targets = lo + (u + 1.0) * 0.5 * (hi - lo)
    q_start = np.array([0.0, 0.1, 0.0, 0.3])
    examples = []
    for p, (ux, uy, uz) in zip(targets, u):
        goal = np.array([
            -0.6 + 0.5 * uz + 0.15 * ux * uz + 0.1 * np.sin(uy),
            0.3 * np.tanh(1.2 * uy) + 0.1 * ux,
            0.2 * np.sin(0.8 * uy + 0.4 * uz),
            0.9 - 0.4 * ux + 0.1 * uy ** 2 + 0.1 * uz ** 2,
        ])
        duration = 1.5 + 0.25 * ux + 0.15 * uy + 0.1 * ux * uz  # in [1, 2]
        t = _sample_times(duration, rate_hz)
        y, yd, ydd = dd.minimum_jerk(q_start, goal, duration=duration, t=t)
        examples.append(dd.Example(query=p, t=t, y=y, yd=yd, ydd=ydd))
    return dd.TrajectoryDatabase(examples)


def arm7_like_database(*, rate_hz: float = SAMPLE_RATE_HZ, seed: int = 7):
    """144 examples x 7 DOF, query dim 3 (one class).

    Queries: 3-D start points on a 4 x 6 x 6 grid (x in [0.4, 0.7], y in [-0.3, 0.3],
    z in [0.2, 0.5] m). The start joint configuration is a smooth function of the start point,
    the goal a smooth function of the start, the duration a smooth function in [2, 3] s.
    Minimum-jerk joint-space trajectories at ~500 Hz with analytic derivatives. The smooth maps
    use fixed coefficients drawn from ``seed``.
    """
    import drake_dmp as dd
    rng = np.random.default_rng(seed)
    u = _unit_grid((4, 6, 6))
    lo, hi = np.array([0.4, -0.3, 0.2]), np.array([0.7, 0.3, 0.5])
    starts = lo + (u + 1.0) * 0.5 * (hi - lo)
    base = np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.8, 0.0])
    A = 0.3 * rng.standard_normal((7, 3))
    C = rng.standard_normal((7, 3))
    D = 0.4 * rng.standard_normal((7, 3))
    offset = 0.3 * rng.standard_normal(7)
    examples = []
    for p, uu in zip(starts, u):
        y0 = base + A @ uu + 0.1 * np.sin(C @ uu)
        goal = y0 + offset + D @ np.tanh(0.8 * uu) + 0.05 * np.cos(C @ uu)
        duration = 2.5 + 0.3 * np.tanh(0.9 * uu[0] + 0.5 * uu[1]) + 0.15 * uu[2] * uu[1]  # in [2, 3]
        t = _sample_times(duration, rate_hz)
        y, yd, ydd = dd.minimum_jerk(y0, goal, duration=duration, t=t)
        examples.append(dd.Example(query=p, t=t, y=y, yd=yd, ydd=ydd))
    return dd.TrajectoryDatabase(examples)


def interior_queries(db, k: int, *, seed: int = 0, margin: float = 0.05) -> np.ndarray:
    """k random queries (k, m) uniformly inside the training queries' bounding box (shrunk by
    ``margin`` of the range on each side), so generalization is interpolation."""
    Q = np.asarray(db.queries)
    lo, hi = Q.min(axis=0), Q.max(axis=0)
    r = hi - lo
    lo, hi = lo + margin * r, hi - margin * r
    rng = np.random.default_rng(seed)
    return np.ascontiguousarray(lo + rng.uniform(size=(k, Q.shape[1])) * (hi - lo))


# ----------------------------------------------------------------------------------------------
# the grasp station holding the arm still (bench_station.py, bench_closed_loop.py)


def station_holding(scenario, q0, *, log_period: float | None = None):
    """The diagram of ``drake_dmp.station.make_station(scenario)`` (subsystem ``station``) with the joint impedance
    law (``CppImpedanceController(gravity_by_driver=True)`` on the arm's control model, the iiwa's constant HIGH
    gains) holding ``q0`` on ``iiwa.feedforward_torque`` and the gripper open (``wsg.position``); with
    ``log_period``, loggers of the sim-only outputs (outcome, contact forces, object and finger states, grip
    force). Returns (diagram, station)."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, SharedPointerSystem

    from drake_dmp import robots
    from drake_dmp.station import gripper_open_width, make_arm_control_plant, make_station
    from drake_dmp.systems.impedance import CppImpedanceController

    arm, gripper = scenario.arm.model_instance, scenario.gripper.model_instance
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", make_station(scenario))
    control_plant = make_arm_control_plant(scenario)
    SharedPointerSystem.AddToBuilder(builder, control_plant)
    law = builder.AddNamedSystem("controller", CppImpedanceController(control_plant, gravity_by_driver=True))
    builder.Connect(station.GetOutputPort(f"{arm}.state_estimated"), law.GetInputPort("state"))
    builder.Connect(law.GetOutputPort("actuation"), station.GetInputPort(f"{arm}.feedforward_torque"))
    for port, value in (("q_desired", q0), ("v_desired", np.zeros(len(q0))), ("stiffness", robots.IIWA_STIFFNESS_HIGH),
                        ("damping", robots.IIWA_DAMPING_HIGH)):
        source = builder.AddSystem(ConstantVectorSource(np.asarray(value, dtype=float)))
        builder.Connect(source.get_output_port(), law.GetInputPort(port))
    width = builder.AddSystem(ConstantVectorSource([gripper_open_width(scenario)]))
    builder.Connect(width.get_output_port(), station.GetInputPort(f"{gripper}.position"))
    if log_period is not None:
        for port in ("outcome", "contact_forces", f"{scenario.grasp.object}.state", f"{gripper}.state",
                     f"{gripper}.force_measured"):
            LogVectorOutput(station.GetOutputPort(port), builder, log_period)
    return builder.Build(), station
