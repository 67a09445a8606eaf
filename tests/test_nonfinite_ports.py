"""The non-finite input rule on every vector input port of every LeafSystem.

For each system, every input port is fixed to a nominal finite value; then one port at a time
gets a NaN, +inf or -inf in one entry, and the system is simulated for a few of its periods and
all its outputs are evaluated. Each port either raises ``NonFiniteInputError`` naming the
system, the port, the entry and the time, or has a documented safe behaviour that the test
checks (NoisyVision's ``p_WO_true``: a dropped frame). Never a hang (every case runs under an
alarm), never a silent non-finite output.

DmpSystem's ports are swept the same way in tests/test_dmp_system.py.
"""

import signal
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

import drake_dmp as dd
from drake_dmp import robots
from drake_dmp.systems import (EndEffectorPoint, GprQuerySystem, GraspMonitor, NoisyVision,
                               PrimitiveSelector, ReachSupervisor, ReachSupervisorConfig,
                               SampledGprQuerySystem, SteppingPattern, SteppingPatternConfig, StiffnessSwitcher,
                               StiffnessSwitcherConfig, VariableImpedanceController, VisionConfig,
                               VisionFaultSchedule)
from drake_dmp.systems._ports import NonFiniteInputError

BAD = {"nan": np.nan, "inf": np.inf, "-inf": -np.inf}
# The non-finite inputs under test make numpy warn before the systems raise.
pytestmark = pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")


def _mpg(query_dim=3, dof=2):
    rng = np.random.default_rng(0)
    examples = []
    for _ in range(6):
        q = rng.uniform(-1, 1, query_dim)
        t = np.linspace(0.0, 1.0, 101)
        y, yd, ydd = dd.minimum_jerk(np.zeros(dof), q[:dof], duration=1.0, t=t)
        examples.append(dd.Example(query=q, t=t, y=y, yd=yd, ydd=ydd))
    return dd.MPG.fit(dd.TrajectoryDatabase(examples), n_basis=5)


def _iiwa_plant():
    from pydrake.multibody.plant import MultibodyPlant
    plant = MultibodyPlant(0.001)
    robots.add_iiwa(plant)
    plant.Finalize()
    return plant


@dataclass
class Case:
    """A system, nominal values for its input ports, how long to simulate, and the ports
    with a safe behaviour (port -> check(system, context))."""

    name: str
    make: Callable
    inputs: dict
    duration: float = 0.05
    safe: dict = field(default_factory=dict)
    prepare: Callable | None = None


def _plant_state():
    q = np.asarray(robots.IIWA_NOMINAL_POSITIONS)
    return np.concatenate([q, np.zeros(7)])


def _vision_dropped_frame(system, context):
    # The estimate is held (finite) and the frames are invalid.
    assert np.all(np.isfinite(system.GetOutputPort("p_WO_estimated").Eval(context)))
    assert system.GetOutputPort("valid").Eval(context)[0] == 0.0


def _reach_mode(mode):
    def prepare(system, context):
        x = context.get_discrete_state(0).CopyToVector()
        x[0] = mode
        context.SetDiscreteState(0, x)
    return prepare


CASES = [
    Case("GprQuerySystem", lambda: GprQuerySystem(_mpg()), {"query": [0.1, 0.2, 0.3]}),
    Case("SampledGprQuerySystem", lambda: SampledGprQuerySystem(_mpg(), period=0.01),
         {"query": [0.1, 0.2, 0.3], "enable": [1.0]}),
    Case("SampledGprQuerySystem(switching)", lambda: SampledGprQuerySystem(mpgs=[_mpg(), _mpg()], period=0.01),
         {"query": [0.1, 0.2, 0.3], "enable": [1.0], "primitive": [1.0]}),
    Case("StiffnessSwitcher", lambda: StiffnessSwitcher(
        config=StiffnessSwitcherConfig(stiffness_high=[100.0] * 3, stiffness_low=[10.0] * 3, damping_high=[5.0] * 3,
                                       damping_low=[1.0] * 3), num_joints=3),
         {"tau_external": [1.0, 0.0, 0.0]}),
    Case("VariableImpedanceController", lambda: VariableImpedanceController(_iiwa_plant(), feedforward_acceleration=True),
         {"state": _plant_state(), "q_desired": np.asarray(robots.IIWA_NOMINAL_POSITIONS), "v_desired": np.zeros(7),
          "stiffness": [100.0] * 7, "damping": [5.0] * 7, "a_desired": np.zeros(7)}),
    Case("EndEffectorPoint", lambda: EndEffectorPoint(plant=_iiwa_plant(), frame_name=robots.IIWA_GRASP_FRAME),
         {"state": _plant_state()}),
    Case("ReachSupervisor(WALK)", lambda: ReachSupervisor(ReachSupervisorConfig(box_lo=[0, 0, 0], box_hi=[1, 1, 1])),
         {"p_CO_estimated": [0.5, 0.5, 0.5], "variance": [0.0], "stepping": [0.0], "phase": [1.0]}),
    Case("ReachSupervisor(REACH)", lambda: ReachSupervisor(ReachSupervisorConfig(box_lo=[0, 0, 0], box_hi=[1, 1, 1])),
         {"phase": [1.0]}, prepare=_reach_mode(1)),
    Case("SteppingPattern", lambda: SteppingPattern(SteppingPatternConfig()),
         {"walk": [1.0], "p_CO_estimated": [0.5, 0.0, 0.0]}, duration=0.6),
    Case("VisionFaultSchedule", lambda: VisionFaultSchedule(period=0.01), {"uniform_in": [0.5, 0.5]}),
    Case("PrimitiveSelector", lambda: PrimitiveSelector(p_WO=[0.5, 0.0, 0.3]),
         {"p_WE": [0.5, -0.1, 0.3], "enable": [1.0]}),
    Case("GraspMonitor", lambda: GraspMonitor(p_grasp=[0.5, 0.0, 0.3], tolerance=0.01, speed=0.05),
         {"p_WE": [0.5, 0.0, 0.3], "v_WE": [0.0, 0.0, 0.0], "mode": [0.0]}),
    Case("NoisyVision", lambda: NoisyVision(VisionConfig()),
         {"p_WO_true": [0.15, -0.13, 0.14], "noise": [0.1, -0.2, 0.3], "uniform": [0.5, 0.5]},
         safe={"p_WO_true": _vision_dropped_frame}),
]
PORT_CASES = [(case, port, bad) for case in CASES for port in case.inputs for bad in BAD]


class _Alarm:
    """A test that hangs fails after ``seconds`` instead of stalling the suite."""

    def __init__(self, seconds: int = 20):
        self.seconds = seconds

    def __enter__(self):
        def handler(signum, frame):
            raise TimeoutError(f"hung for {self.seconds} s")
        self.previous = signal.signal(signal.SIGALRM, handler)
        signal.alarm(self.seconds)

    def __exit__(self, *exc):
        signal.alarm(0)
        signal.signal(signal.SIGALRM, self.previous)


def _run(case: Case, values: dict):
    system = case.make()
    system.set_name("sut")
    context = system.CreateDefaultContext()
    for name, value in values.items():
        system.GetInputPort(name).FixValue(context, np.asarray(value, dtype=float))
    if case.prepare is not None:
        case.prepare(system, context)
    simulator = Simulator(system, context)
    simulator.AdvanceTo(case.duration)
    outputs = {}
    for i in range(system.num_output_ports()):
        port = system.get_output_port(i)
        value = port.Eval(simulator.get_context())
        if hasattr(value, "__len__") and not isinstance(value, str):
            outputs[port.get_name()] = np.asarray(value, dtype=float)
    return system, simulator.get_context(), outputs


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_nominal_inputs_give_finite_outputs(case):
    with _Alarm():
        _, _, outputs = _run(case, case.inputs)
    assert outputs
    for name, value in outputs.items():
        assert np.all(np.isfinite(value)), name


@pytest.mark.parametrize("case, port, bad", PORT_CASES,
                         ids=[f"{c.name}-{p}-{b}" for c, p, b in PORT_CASES])
def test_a_non_finite_input_is_an_error_naming_it_or_safe(case, port, bad):
    values = {k: np.array(v, dtype=float) for k, v in case.inputs.items()}
    entry = len(values[port]) - 1
    values[port][entry] = BAD[bad]
    with _Alarm():
        if port in case.safe:
            system, context, outputs = _run(case, values)
            case.safe[port](system, context)
            for name, value in outputs.items():
                assert np.all(np.isfinite(value)), name
            return
        with pytest.raises(NonFiniteInputError) as info:
            _run(case, values)
    message = str(info.value)
    assert "'sut'" in message and f"input port '{port}'" in message
    assert f"entry {entry} is" in message and "at t = " in message


def test_every_system_port_is_swept():
    """The sweep covers every vector input port of the systems it builds."""
    for case in CASES:
        system = case.make()
        ports = {system.get_input_port(i).get_name() for i in range(system.num_input_ports())
                 if system.get_input_port(i).get_data_type().name == "kVectorValued"}
        if case.name == "ReachSupervisor(REACH)":
            continue  # the REACH-mode read of the phase; the WALK case sweeps every port
        assert ports == set(case.inputs), case.name


def test_vision_first_frame_not_finite_holds_the_default_estimate():
    """A non-finite object position at t = 0 no longer leaves a NaN estimate."""
    vision = NoisyVision(VisionConfig())
    context = vision.CreateDefaultContext()
    default = vision.GetOutputPort("p_WO_estimated").Eval(context).copy()
    vision.GetInputPort("p_WO_true").FixValue(context, [np.nan, 0.0, 0.0])
    vision.GetInputPort("noise").FixValue(context, [0.0, 0.0, 0.0])
    vision.GetInputPort("uniform").FixValue(context, [0.5, 0.5])
    simulator = Simulator(vision, context)
    simulator.AdvanceTo(0.1)
    np.testing.assert_array_equal(vision.GetOutputPort("p_WO_estimated").Eval(context), default)
    assert vision.GetOutputPort("valid").Eval(context)[0] == 0.0
    # The object appears: the next frame is accepted.
    vision.GetInputPort("p_WO_true").FixValue(context, [0.15, -0.13, 0.14])
    simulator.AdvanceTo(0.2)
    assert vision.GetOutputPort("valid").Eval(context)[0] == 1.0


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_port_accessors_as_drake_systems_have(case):
    """get_<name>_input_port() / get_<name>_output_port() for every port."""
    system = case.make()
    for kind, count, get in (("input", system.num_input_ports(), system.get_input_port),
                             ("output", system.num_output_ports(), system.get_output_port)):
        for i in range(count):
            port = get(i)
            accessor = getattr(system, f"get_{port.get_name()}_{kind}_port")
            assert accessor().get_index() == port.get_index()
            assert f"get_{port.get_name()}_{kind}_port" in dir(system)
    with pytest.raises(AttributeError, match="has no input port 'no_such'; its input ports are"):
        system.get_no_such_input_port()
