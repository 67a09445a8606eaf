"""The station and the controller in one diagram, connected by port names: directly, or with the
simulated station behind the robot's LCM messages.

    loop = add_station_loop(builder, scenario=scenario, controller_config=config, mpgs=mpgs, pushes=pushes)
    loop = add_station_loop(builder, ..., lcm=DrakeLcm("memq://"))     # the same controller over LCM

Directly: :func:`~drake_dmp.station.make_station` ("station") and
:func:`~drake_dmp.controller.make_dmp_controller` ("controller", on its own copy of the arm's model).
Over LCM: one ``LcmInterfaceSystem`` ("lcm_interface"), :func:`~drake_dmp.station.make_hardware_sim`
("hardware_sim"), the station's LCM interface ("station_interface") and the controller, its loop at the
status period (its switcher's period and its control plant's step) with a status hold. Either way a
:class:`~drake_dmp.systems.sources.PerturbationSource` ("perturbation_source") pushes the simulated plant
through ``applied_spatial_force``.
"""

import dataclasses

from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem

from drake_dmp.controller import DmpControllerConfig, StatusHoldConfig, connect_by_name, make_dmp_controller
from drake_dmp.station import Scenario, make_arm_control_plant, make_hardware_sim, make_station
from drake_dmp.systems.builders.lcm import IiwaLcmConfig
from drake_dmp.systems.lcm import LcmChannelRelay
from drake_dmp.systems.sources import PerturbationSource

__all__ = ["StationLoop", "add_station_loop"]


@dataclasses.dataclass
class StationLoop:
    """What :func:`add_station_loop` added: ``station`` (the simulated station, or the hardware sim behind
    LCM), ``interface`` (the station's LCM interface; None directly), ``controller``, ``perturbation``, the
    simulated ``plant``, the port names ``connected`` between the controller and the station (or its
    interface), the ``relay`` of a status drop (None without one) and the ``lcm``."""

    station: Diagram
    interface: Diagram | None
    controller: Diagram
    perturbation: PerturbationSource
    plant: object
    connected: list[str] = dataclasses.field(default_factory=list)
    relay: LcmChannelRelay | None = None
    lcm: object = None


def add_station_loop(builder: DiagramBuilder, *, scenario: Scenario, controller_config: DmpControllerConfig, mpgs,
                     query_bounds=None, pushes=(), lcm=None, lcm_config: IiwaLcmConfig | None = None,
                     status_drop=()) -> StationLoop:
    """Adds the loop of the module docstring to ``builder``.

    Args:
        scenario: the station's :class:`~drake_dmp.station.Scenario`.
        controller_config, mpgs, query_bounds: the controller's (over LCM its switcher's period and its status
            hold are set from ``lcm_config``; the caller's config is not changed).
        pushes: :class:`~drake_dmp.systems.sources.PushConfig` s on the simulated plant.
        lcm: None: directly; a ``DrakeLcm`` (``memq://`` in one process): the station behind LCM.
        lcm_config: channels, periods and the watchdog's timeouts (default :class:`IiwaLcmConfig`).
        status_drop: (t_start, duration) windows whose status messages are lost: the hardware sim publishes on
            ``<status_channel>_STATION`` and an :class:`~drake_dmp.systems.lcm.LcmChannelRelay` copies the others.
    """
    relay, interface = None, None
    if lcm is None:
        if status_drop or lcm_config is not None:
            raise ValueError("add_station_loop: lcm_config and status_drop need an lcm")
        station = builder.AddNamedSystem("station", make_station(scenario))
        robot, plant, control_plant = station, station.GetSubsystemByName("plant"), make_arm_control_plant(scenario)
    else:
        config = (lcm_config or IiwaLcmConfig()).check("add_station_loop")
        period, sim_config = config.status_period, config
        if status_drop:
            sim_config = dataclasses.replace(config, status_channel=f"{config.status_channel}_STATION")
            relay = LcmChannelRelay(lcm, source=sim_config.status_channel, target=config.status_channel,
                                    drop=status_drop)
        builder.AddNamedSystem("lcm_interface", LcmInterfaceSystem(lcm))
        station = builder.AddNamedSystem("hardware_sim", make_hardware_sim(
            scenario, lcm=lcm, lcm_config=sim_config, lcm_interface=False))
        interface = robot = builder.AddNamedSystem("station_interface", make_station(
            scenario, hardware=True, lcm=lcm, lcm_config=config, lcm_interface=False))
        plant = station.GetSubsystemByName("station").GetSubsystemByName("plant")
        control_plant = make_arm_control_plant(scenario, time_step=period)
        controller_config = dataclasses.replace(
            controller_config, switcher=dataclasses.replace(controller_config.switcher, period=period),
            status_hold=StatusHoldConfig(period=period, timeout_periods=config.timeout_periods,
                                         recovery_periods=config.recovery_periods))
    controller = builder.AddNamedSystem("controller", make_dmp_controller(
        controller_config, mpgs=mpgs, control_plant=control_plant, query_bounds=query_bounds))
    connected = connect_by_name(builder, controller, robot)
    source = builder.AddNamedSystem("perturbation_source", PerturbationSource(plant=plant, pushes=list(pushes)))
    builder.Connect(source.GetOutputPort("spatial_forces"), station.GetInputPort("applied_spatial_force"))
    if source.HasInputPort("body_poses"):
        builder.Connect(station.GetOutputPort("body_poses"), source.GetInputPort("body_poses"))
    return StationLoop(station=station, interface=interface, controller=controller, perturbation=source, plant=plant,
                       connected=connected, relay=relay, lcm=lcm)
