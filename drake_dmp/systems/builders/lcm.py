"""The LCM side of the Sec. 3.3 controller over Drake's iiwa LCM interface: :class:`IiwaLcmConfig`, the
channels and periods of the iiwa's and the gripper's messages.

The pieces that talk LCM are elsewhere: the robot's ports over LCM are
``drake_dmp.station.make_station(scenario, hardware=True)`` (:func:`drake_dmp.station.make_hardware_interface`),
the simulated station behind the same messages :func:`drake_dmp.station.make_hardware_sim` (started with
:func:`drake_dmp.station.prime_hardware_sim`), and the controller that holds the arm when the status stops
:func:`drake_dmp.controller.make_dmp_controller` with a ``StatusHoldConfig``; the message checks, the watchdog, the
hold and the relay are in :mod:`drake_dmp.systems.lcm`. ``experiments/iiwa_switching/over_lcm.build_over_lcm``
wires them into one diagram on one memq LCM.
"""

import dataclasses

import numpy as np

__all__ = ["IiwaLcmConfig"]


@dataclasses.dataclass
class IiwaLcmConfig:
    """The LCM side of the station's interface, the hardware sim and the controller's status hold (loads with
    ``yaml_load_typed``).

    Attributes:
        status_channel, command_channel: the iiwa driver's channels.
        status_period: s; the driver publishes a status every FRI step (drake-iiwa-driver:
            5 ms, Drake's ``kIiwaLcmStatusPeriod``). The interface sends a command once per status
            period (the controller's loop runs at it); the hardware sim publishes at this period.
        command_offset: s after each status tick at which the interface sends the command
            (it must have received that tick's status: in one diagram a message published at
            t is read by the subscribers at t, after that time's other updates, so a command
            at the same t would use the previous status). One plant step.
        timeout_periods: the watchdog holds after more than this many status periods without
            a new status message (the controller's ``StatusHoldConfig``).
        recovery_periods: consecutive status periods without staleness that end the hold (20:
            0.1 s of the stiff hold on fresh measurements stops an arm that coasted while the
            messages were away, before the DMP restarts from rest where the arm is).
        wait_for_status: s of wall-clock time ``Simulator.Initialize()`` waits for the first
            status message (the interface against a robot or another process; 0 in one process,
            where :func:`drake_dmp.station.prime_hardware_sim` delivers the first one).
        wsg_command_channel, wsg_status_channel: the gripper's channels (Drake's
            ``SchunkWsgDriver`` names), used when the scenario has a gripper.
        wsg_status_period: s, the gripper status (Drake's WSG driver and firmware: 50 ms); the
            gripper command goes out with the arm's command, every status period.
    """

    status_channel: str = "IIWA_STATUS"
    command_channel: str = "IIWA_COMMAND"
    status_period: float = 0.005
    command_offset: float = 0.001
    timeout_periods: int = 3
    recovery_periods: int = 20
    wait_for_status: float = 0.0
    wsg_command_channel: str = "SCHUNK_WSG_COMMAND"
    wsg_status_channel: str = "SCHUNK_WSG_STATUS"
    wsg_status_period: float = 0.05

    def check(self, where: str) -> "IiwaLcmConfig":
        if not self.status_channel or not self.command_channel or self.status_channel == self.command_channel:
            raise ValueError(f"{where}: status_channel and command_channel must be two different names, got "
                             f"{self.status_channel!r}, {self.command_channel!r}")
        if not (np.isfinite(self.status_period) and self.status_period > 0):
            raise ValueError(f"{where}: status_period must be > 0, got {self.status_period!r}")
        if not (0.0 <= self.command_offset < self.status_period):
            raise ValueError(f"{where}: command_offset must be in [0, status_period = {self.status_period}), got "
                             f"{self.command_offset!r}")
        channels = [self.status_channel, self.command_channel, self.wsg_command_channel, self.wsg_status_channel]
        if len(set(channels)) != 4 or not all(channels):
            raise ValueError(f"{where}: the four channels must be different names, got {channels}")
        if not (np.isfinite(self.wsg_status_period) and self.wsg_status_period > 0):
            raise ValueError(f"{where}: wsg_status_period must be > 0, got {self.wsg_status_period!r}")
        if not (self.wait_for_status >= 0.0):
            raise ValueError(f"{where}: wait_for_status must be >= 0 s, got {self.wait_for_status!r}")
        return self
