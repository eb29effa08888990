"""The seam's Observation built from telemetry and fire reports: positions (LOCAL_POSITION_NED,
NED -> the scenario's east/north), temperatures (THERMAL_READING or the standard NAMED_VALUE_FLOAT
fallback), fires (FIRE_REPORT), issue 14's tank, battery and docked state from standard
BATTERY_STATUS, EXTENDED_SYS_STATE and the HEARTBEAT; the sim clock on the world's step grid."""
from __future__ import annotations

import math

import numpy as np

from mission.link.mavlink.fleet import VehicleLink
from mission.link.mavlink.config import (
    BATTERY_MODE_HOT_SWAP, CHARGE_STATE_CHARGING, LANDED_ON_GROUND, NAMED_DTDT, NAMED_TEMP,
)
from vehicle_sim.protocol import FIRE_FLAG_DETECTED
from vehicle_sim.seam import Observation


class Observing:
    """Part of ``MavlinkMission``: the Observation of the current tick (lockstep) or of the
latest telemetry (real time)."""

    def _sim_time(self) -> float:
        alive = self._alive() or list(self.fleet)
        return self._snap(max(l.time_ms for l in alive) / 1000.0)

    def _snap(self, t_s: float) -> float:
        """A sim time on the world's physics-step grid, computed as the world computes it."""
        dt = self.physics.physics_dt_s
        return round(t_s / dt) * dt

    def observe(self) -> Observation:
        """The seam's Observation from the latest telemetry (lockstep: of the current tick)."""
        n, n_f = self.n, self.n_f
        t = self._sim_time()
        t_ms = int(round(t * 1000))
        p, v = np.zeros((n, 2)), np.zeros((n, 2))
        T, dTdt = np.zeros(n), np.zeros(n)
        P = np.zeros((n, n_f))
        centre = np.full((n_f, 2), np.nan)
        fa, fb = np.full(n_f, np.nan), np.full(n_f, np.nan)
        # the wind-driven fire model's orientation (FIRE_REPORT.axis_angle); None: all 0
        ft = np.full(n_f, np.nan) if self.setup.physics.fire_model != "paper" else None
        alive = np.zeros(n, dtype=bool)
        fresh_ms = int(self.cfg.report_fresh_s * 1000)
        for l in self.fleet:
            k = l.instance
            if l.ned is not None:
                p[k] = (l.ned[1], l.ned[0])              # scenario x = east = NED y
                v[k] = (l.ned_vel[1], l.ned_vel[0])
            if self._dialect(l):
                if l.thermal is not None:
                    T[k], dTdt[k] = l.thermal.excess_temperature, l.thermal.dtdt
            else:                                           # the standard fallback, if any
                T[k], dTdt[k] = self._named_temperature(l, t_ms, fresh_ms)
            if l.lost:
                continue
            alive[k] = True
            for j, f in l.fires.items():           # FIRE_REPORTs: floats as decoded (float32)
                fresh = (f.tick == self.tick) if self.cfg.lockstep else \
                    (t_ms - f.time_boot_ms <= fresh_ms)
                if not (0 <= j < n_f and fresh):
                    continue
                P[k, j] = f.probability
                if f.flags & FIRE_FLAG_DETECTED:
                    centre[j] = (f.centre_east, f.centre_north)
                    fa[j], fb[j] = f.semi_axis_east, f.semi_axis_north
                    if ft is not None:
                        ft[j] = f.axis_angle
                    self.m.seen_area[j] = max(self.m.seen_area[j], math.pi * fa[j] * fb[j])
        return Observation(t=t, p=p, v=v, T=T, dTdt=dTdt, P=P, fire_centre=centre, fire_a=fa,
                           fire_b=fb, alive=alive, fire_theta=ft, **self._resources())

    def _resources(self) -> dict:
        """Issue 14's Observation fields from standard telemetry only (docs/mission_layer.md):
        ``water_kg`` from the tank's BATTERY_STATUS (id 1: current_consumed in mL of a
        tank_capacity_kg tank, as ArduPilot's fuel-level monitors report it), ``battery_frac``
        from the flight battery's (id 0: current_consumed mAh of BAT1_CAPACITY / BATT_CAPACITY),
        ``docked``: 4 disarmed or landed (EXTENDED_SYS_STATE), 3 armed in a mode the mission
        layer did not command (the autopilot's failsafe), 2 battery mode HOT_SWAP, 1 the tank's
        charge_state CHARGING (refilling), else 0."""
        if not self.resources_on:
            return {}
        scn = self.setup.scenario
        water = None if scn.water is None else np.full(self.n, float(scn.water.tank_capacity_kg))
        batt = None if scn.battery is None else np.ones(self.n)
        for l in self.fleet:
            k = l.instance
            tank, pack = l.batteries.get(1), l.batteries.get(0)
            if water is not None and tank is not None and tank.current_consumed >= 0:
                cap_ml = int(round(scn.water.tank_capacity_kg * 1000))
                water[k] = (cap_ml - int(tank.current_consumed)) / 1000.0
            if batt is not None and pack is not None and pack.current_consumed >= 0:
                cap = scn.battery.capacity_mah
                batt[k] = (cap - int(pack.current_consumed)) / cap
            state = 0
            if not l.armed or l.landed_state == LANDED_ON_GROUND:
                state = 4
            elif l.custom_mode is not None and l.custom_mode != l.conv.mission_mode:
                state = 3
            elif pack is not None and getattr(pack, "mode", 0) == BATTERY_MODE_HOT_SWAP:
                state = 2
            elif tank is not None and getattr(tank, "charge_state", 0) == CHARGE_STATE_CHARGING:
                state = 1
            if self._mission_on and state == 3 and self.docked[k] != 3:
                self.failsafes[k] += 1
            self.docked[k] = state
        return {"water_kg": water, "battery_frac": batt, "docked": self.docked.copy()}

    def _dialect(self, link: VehicleLink) -> bool:
        """Whether ``link``'s temperature comes in our dialect's THERMAL_READING: from the
        autopilot (our simulator) or from a companion of the vehicle (``swarmfire sense``), which
        the mission layer takes exactly as the autopilot's own."""
        return self.cfg.sensors == "auto" and (link.instance in self.dialect_sensors or
                                               link.companion is not None)

    @staticmethod
    def _named_temperature(link: VehicleLink, t_ms: int, fresh_ms: int) -> tuple[float, float]:
        """A companion computer's temperature detector on standard messages: NAMED_VALUE_FLOAT
        ``SF_TEMP`` (excess temperature, K) and ``SF_DTDT`` (its rate, K/s), each used while no
        older than ``report_fresh_s``; 0 without them (no temperature sensor)."""
        def fresh(name):
            got = link.named.get(name)
            if got is None or t_ms - got[0] > fresh_ms:
                return 0.0
            return float(np.float32(got[1]))
        return fresh(NAMED_TEMP), fresh(NAMED_DTDT)
