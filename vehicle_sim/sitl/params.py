"""Parameter protocol: PARAM_REQUEST_LIST, PARAM_REQUEST_READ, PARAM_SET -> PARAM_VALUE.

PX4 flavour: names as PX4 spells them where PX4 has the parameter, REAL32 values sent as they are
and INT32 values byte-wise (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE, as PX4 does).  The
model parameters of the shared world (eqs 5-8, quench) are read-only mirrors: the world steps
every vehicle with one set of them, so a PARAM_SET on one answers the unchanged value and a
STATUSTEXT.  An unknown name gets no answer (as PX4).
"""
from __future__ import annotations

import math

from vehicle_sim.scenario.models import PhysicsParams
from vehicle_sim.protocol import param_float_to_int, param_int_to_float

__all__ = ["Params", "HANDLERS", "INT8", "INT16", "INT32", "REAL32"]

INT8, INT16, REAL32, INT32 = 2, 4, 9, 6    # MAV_PARAM_TYPE


def world_rows(p: PhysicsParams) -> list:
    """The shared world's area, sensing (eq 8) and spray rows, the same in every flavour: read-only
    mirrors but for the tank and the endurance."""
    return [
        ("SIM_AREA_W_M", p.width_m, REAL32, False),
        ("SIM_AREA_H_M", p.height_m, REAL32, False),
        ("SENS_SIGMA_M", p.sigma_m, REAL32, False),              # sigma of eq 8
        ("SENS_GAMMA", p.gamma, REAL32, False),
        ("SENS_R_SEN_M", p.sensing_radius_m, REAL32, False),
        ("SPR_FLOW_KGS", p.quench_rate_m2ps * p.critical_flow_rate, REAL32, False),
        ("SPR_RANGE_M", p.spray_range_m, REAL32, False),
        ("SPR_SWATH_M", p.spray_swath_m, REAL32, False),
        ("SPR_TANK_KG", 0.0, REAL32, True),      # 0: unlimited water
        ("BAT_ENDUR_S", p.time_cap_s, REAL32, True),
    ]


class Params:
    """Ordered parameter table of one vehicle: name -> (value, MAV_PARAM_TYPE, writable).

    ``encoding``: how an integer goes in PARAM_VALUE's float, "bytewise" (PX4:
    MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE) or "c_cast" (ArduPilot: the value converted
    to float).  ``aliases``: name -> callable(params) for a PX4 name the shared vehicle layer
    reads (``flight``, ``server``) that another flavour spells and scales its own way."""

    def __init__(self, physics: PhysicsParams, sysid: int, speedup: float, *, rows=None,
                 encoding: str = "bytewise", aliases: dict | None = None):
        self.encoding = encoding
        self.aliases = dict(aliases or {})
        if rows is None:
            rows = self.px4_rows(physics, sysid, speedup)
        self.names = [r[0] for r in rows]
        self.table = {r[0]: [float(r[1]) if r[2] == REAL32 else int(r[1]), r[2], r[3]] for r in rows}
        self.defaults = {name: row[0] for name, row in self.table.items()}   # the values at boot

    @staticmethod
    def px4_rows(physics: PhysicsParams, sysid: int, speedup: float) -> list:
        p = physics
        return [
            ("MAV_SYS_ID", sysid, INT32, False),
            ("MAV_TYPE", 2, INT32, False),
            ("MIS_TAKEOFF_ALT", p.altitude_m, REAL32, True),
            ("RTL_RETURN_ALT", p.altitude_m, REAL32, True),
            ("NAV_ACC_RAD", 10.0, REAL32, True),      # m: waypoint acceptance radius (PX4 default)
            ("NAV_MC_ALT_RAD", 0.8, REAL32, True),    # m: multicopter altitude acceptance
            ("COM_OF_LOSS_T", 1.0, REAL32, True),
            ("COM_DISARM_LAND", 2.0, REAL32, True),
            ("MPC_Z_VEL_MAX_UP", 3.0, REAL32, True),
            ("MPC_Z_VEL_MAX_DN", 1.5, REAL32, True),
            ("MPC_XY_CRUISE", p.cruise_speed_mps, REAL32, False),   # V0 of eq 6
            ("MPC_XY_VEL_MAX", p.max_speed_mps, REAL32, False),   # |v_r| limit
            ("SIM_LAMBDA", p.lam, REAL32, False),                    # lambda of eq 5
            ("SIM_TAU_M", p.tau_m, REAL32, False),                   # tau of eq 6
            ("SIM_SPEEDUP", speedup, REAL32, False),
            *world_rows(p),
            # geofence (src/modules/navigator/geofence_params.c): the area is the fence
            ("GF_ACTION", 1, INT32, True),           # 1 = warning (PX4's default)
            ("GF_MAX_HOR_DIST", 0.0, REAL32, True),  # m from home, 0 = off
            ("GF_MAX_VER_DIST", 0.0, REAL32, True),  # m above home, 0 = off
        ]

    def __getitem__(self, name: str) -> float:
        if name not in self.table and name in self.aliases:
            return self.aliases[name](self)
        return self.table[name][0]

    def __contains__(self, name: str) -> bool:
        return name in self.table

    def __len__(self) -> int:
        return len(self.names)

    def wire_value(self, name: str) -> float:
        value, ptype, _ = self.table[name]
        if ptype == REAL32 or self.encoding == "c_cast":
            return float(value)
        return param_int_to_float(value)

    def set_from_wire(self, name: str, wire: float, ptype: int) -> bool:
        """Set a writable parameter from its wire value; False when refused."""
        value, own_type, writable = self.table[name]
        if not writable:
            return False
        if own_type != REAL32:
            if self.encoding == "c_cast" or ptype == REAL32:
                if not math.isfinite(wire):
                    return False
                new = int(round(wire))
            else:
                new = param_float_to_int(wire)
        else:
            new = float(wire)
            if not math.isfinite(new) or new < 0.0:
                return False
        self.table[name][0] = new
        return True


def _send_value(v, name: str) -> None:
    prm = v.params
    v.send(v.mav.param_value_encode(name.encode(), prm.wire_value(name), prm.table[name][1],
                                    len(prm), prm.names.index(name)))


def handle_request_list(sim, v, msg) -> None:
    for name in v.params.names:
        _send_value(v, name)


def handle_request_read(sim, v, msg) -> None:
    prm = v.params
    if msg.param_index >= 0:
        if msg.param_index < len(prm):
            _send_value(v, prm.names[msg.param_index])
        return
    if msg.param_id in prm.table:       # (pymavlink's str, cut at its NUL)
        _send_value(v, msg.param_id)


def handle_set(sim, v, msg) -> None:
    prm, name = v.params, msg.param_id
    if name not in prm.table:
        return
    if not prm.set_from_wire(name, msg.param_value, msg.param_type):
        v.statustext(4, f"Param {name} is read-only or invalid")
    _send_value(v, name)


HANDLERS = {
    "PARAM_REQUEST_LIST": handle_request_list,
    "PARAM_REQUEST_READ": handle_request_read,
    "PARAM_SET": handle_set,
}
