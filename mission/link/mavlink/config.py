"""What a MAVLink mission is told (``LinkConfig``: ports, rates, timeouts, in wall or sim
seconds as each field says) and how it fails (``LinkError``)."""
from __future__ import annotations

from dataclasses import dataclass

from vehicle_sim.protocol import DEFAULT_BASE_PORT


class LinkError(RuntimeError):
    pass


@dataclass
class LinkConfig:
    base_port: int = DEFAULT_BASE_PORT
    host: str = "127.0.0.1"
    lockstep: bool = False
    gcs: tuple[str, int] | None = None       # where to announce swarm phases (NAMED_VALUE_INT)
    heartbeat_timeout_s: float = 3.0         # wall s without HEARTBEAT: vehicle lost
    connect_timeout_s: float = 15.0          # wall s for every vehicle's first HEARTBEAT
    command_timeout_s: float = 0.5           # wall s per COMMAND_LONG try (MAVSDK: 3 x 0.5 s)
    command_retries: int = 3
    setup_timeout_s: float = 60.0            # wall s for health, takeoff and offboard
    takeoff_timeout_sim_s: float = 180.0     # sim s for the climb
    setpoint_interval_s: float = 0.2         # real time: re-send setpoints every 0.2 sim s (5 Hz)
    report_fresh_s: float = 1.5              # real time: a FIRE_REPORT counts this many sim s
    linger_s: float = 5.0                    # sim s flown after the end (a GCS sees fires silent)
    time_cap_s: float | None = None          # default: the scenario's [mission] time_cap_s
    wall_timeout_s: float | None = None      # give up (not completed) after this many wall s
    verbose: bool = True
    signing_key: bytes | None = None         # MAVLink 2 signing on every frame sent and received
    tick_resend_s: float = 1.0               # lockstep: repeat tick (+ setpoint) after this many wall s
    tick_copies: int = 1                     # lockstep: datagrams (setpoint + tick) per attempt
    lost_after_ticks: int = 0                # lockstep: lost after this many unanswered tick
    #                                          attempts in a row (0: heartbeat_timeout_s / tick_resend_s)
    stall_timeout_s: float = 60.0            # lockstep: nothing from any vehicle this long: all lost
    spray_resend_s: float = 0.25             # wall s between re-sends of an un-ACKed sprayer command
    sensor_rate_hz: float | None = None      # real time: ask for FIRE_REPORT/THERMAL_READING at this
    #                                          rate (SET_MESSAGE_INTERVAL); None: the vehicle's 1 Hz
    resume_every_s: float = 1.0              # wall s between OFFBOARD re-requests to a vehicle in Hold
    progress_every_s: float = 60.0           # sim s between "progress" lines on stderr (0: none)
    sensors: str = "auto"                    # "auto": our dialect's THERMAL_READING/FIRE_REPORT
    #                                          where a vehicle gives them, else the standard fallback;
    #                                          "standard": only what any autopilot could send
    stream_rate_hz: float = 10.0             # ArduPilot, real time: LOCAL_POSITION_NED etc. asked
    #                                          at this rate (ArduPilot's autotest uses 10 Hz)
    autopilots: tuple | None = None          # expected per vehicle ("px4"/"ardupilot"), checked
