"""What a MAVLink mission is told (``LinkConfig``: ports, rates, timeouts, in wall or sim
seconds as each field says), how it fails (``LinkError``), the MAVLink numbers it uses (standard
common.xml; our dialect's come from ``vehicle_sim.protocol``) and what it tells its user on
stderr while it flies (``log``, ``Progress``)."""
from __future__ import annotations

import re
import sys
from dataclasses import dataclass

import numpy as np

from vehicle_sim.protocol import DEFAULT_BASE_PORT, Px4Mode, px4_custom_mode

# MAVLink ids used (standard common.xml)
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_DO_SET_ACTUATOR = 187
MAV_CMD_MISSION_START = 300
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MAV_DATA_STREAM_EXTENDED_STATUS, MAV_DATA_STREAM_POSITION, MAV_DATA_STREAM_EXTRA3 = 2, 6, 12
MAV_PARAM_TYPE_INT16 = 4
# the standard fallback of a companion computer's temperature detector (docs/mission_layer.md)
NAMED_TEMP, NAMED_DTDT = "SF_TEMP", "SF_DTDT"
MSG_SYS_STATUS, MSG_LOCAL_POSITION_NED, MSG_EXTENDED_SYS_STATE = 1, 32, 245
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_DENIED = 2
ANY_RESULT = tuple(range(256))     # _commands(ok=...): every ACK result accepted (checked after)
MAV_FRAME_LOCAL_NED = 1
# type_mask bits mean ignore: acceleration (0x1C0), yaw (0x400), yaw rate (0x800) ignored;
# position x, y, z and velocity vx, vy, vz used (vz = 0).  0x0DC0, ArduPilot's "position +
# velocity"; PX4 takes it too.
TYPE_MASK_POS_VEL = 0x0DC0
HEALTH_BITS = 0x1 | 0x2 | 0x4 | 0x20          # gyro, accel, mag, GPS (what MAVSDK's health_all_ok needs)
PREARM_BIT = 0x10000000
MODE_OFFBOARD = px4_custom_mode(Px4Mode.MAIN_OFFBOARD)
LANDED_ON_GROUND = 1                  # MAV_LANDED_STATE_ON_GROUND
BATTERY_MODE_HOT_SWAP = 2             # MAV_BATTERY_MODE_HOT_SWAP: the battery swap at a base
CHARGE_STATE_CHARGING = 7             # MAV_BATTERY_CHARGE_STATE_CHARGING: the tank refilling
MODE_HOLD = px4_custom_mode(Px4Mode.MAIN_AUTO, Px4Mode.SUB_LOITER)
FIRE_OUT_PATTERN = re.compile(r"^FIRE (\d+) OUT ([0-9.]+)s peak ([0-9.eE+-]+)m2$")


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


class Progress:
    """Progress of a long flight: a tqdm bar (sim time against the cap, with an ETA) on a
    terminal, else a machine-readable line every ``progress_every_s`` sim seconds,
    ``swarmfire mission: progress T CAP FIRES_OUT N_F``, that ``swarmfire sitl`` turns into its own
    bar.  Quiet with ``--quiet``."""

    def __init__(self, cfg: LinkConfig, t0: float, cap: float, n_f: int):
        self.cfg, self.t0, self.cap, self.n_f = cfg, t0, cap, n_f
        self.bar = None
        self.next_line = t0
        if cfg.verbose and sys.stderr.isatty():
            from tqdm import tqdm
            self.bar = tqdm(total=round(cap), unit="sim-s", desc="mission", dynamic_ncols=True)

    def update(self, t: float, metrics) -> None:
        out = int(np.sum(np.isfinite(metrics.out_time)))
        if self.bar is not None:
            self.bar.n = min(round(t - self.t0), self.bar.total)
            self.bar.set_postfix_str(f"fires out {out}/{self.n_f}", refresh=True)
        elif self.cfg.verbose and self.cfg.progress_every_s > 0 and t >= self.next_line:
            print(f"swarmfire mission: progress {t - self.t0:.0f} {self.cap:.0f} {out} {self.n_f}",
                  file=sys.stderr, flush=True)
            self.next_line = t + self.cfg.progress_every_s

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def log(cfg: LinkConfig, text: str) -> None:
    if cfg.verbose:
        print(f"swarmfire mission: {text}", file=sys.stderr, flush=True)
