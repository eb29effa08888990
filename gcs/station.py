"""The ground station as a library: ``GroundStation`` joins the link, the fleet table, the fire
fusion, the metrics and the tlog.  The CLI (``gcs.cli``) and any orchestrator embed it the same
way::

    gs = GroundStation(listen=("127.0.0.1", 14550), scenario=scn, tlog_path="run.tlog")
    try:
        while not done:
            gs.poll(0.1)            # read, decode, log and account everything that arrived
            ... gs.fleet, gs.fires, gs.metrics() ...
    finally:
        gs.close()                  # tlog flushed and closed
    json.dump(gs.summary(), f)

``handle(msg, src)`` takes one decoded message directly (tests, in-process feeds).  The station
works from MAVLink alone: the scenario, when given, supplies only the fire count, the initial
fire sizes for FER, the model constants of the fusion (spread rate, sensing and spray radii) and
the truth the estimates are scored against.
"""
from __future__ import annotations

import math
import re
import time

from vehicle_sim.protocol import load_dialect

from gcs.decode import UNDECODED, gcs_dialect
from gcs.fleet import DEFAULT_SPRAY_RANGE_M, Fleet
from gcs.fusion import FireFusion, FusionParams
from gcs.link import UdpLink
from gcs.metrics import fire_rows, mission_metrics
from gcs.resources import resource_view
from gcs.tlog import TlogWriter

__all__ = ["GroundStation", "SUMMARY_SCHEMA_VERSION"]

SUMMARY_SCHEMA_VERSION = 1
# Ground truth the simulator may share in a STATUSTEXT when the world puts a fire out (out time,
# peak area).  Recorded for scoring the estimates only; never fed into the fusion or metrics.
TRUTH_OUT_RE = re.compile(r"^FIRE (\d+) OUT ([0-9.]+)s peak ([0-9.eE+-]+)m2$")
CHECK_OUT_EVERY_S = 0.1
# ArduPilot streams nothing until a station asks (GCS_Common.cpp: SRx_* stream rates); the station
# asks a vehicle whose HEARTBEAT says autopilot 3 for every stream group at 4 Hz, as MAVProxy
# does (REQUEST_DATA_STREAM, MAV_DATA_STREAM_ALL), once it has heard only HEARTBEATs from it for
# STREAM_WAIT_S (a simulator's --gcs-out streams arrive at once: no second copy asked), and again
# while nothing else comes from it.
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_DATA_STREAM_ALL = 0
ARDUPILOT_STREAM_HZ = 4
STREAM_ASK_EVERY_S = 3.0
STREAM_WAIT_S = 1.5


class GroundStation:
    def __init__(self, listen: tuple[str, int] | None = ("127.0.0.1", 14550),
                 targets: list[tuple[str, int]] | None = None, *, scenario=None,
                 tlog_path=None, dialect=None, fusion_params: FusionParams | None = None,
                 clock=time.monotonic):
        # common + our dialect + ardupilotmega (gcs/decode.py): an ArduPilot vehicle's own
        # messages decoded, not counted as bad frames or as sequence loss
        self.dialect = gcs_dialect(dialect if dialect is not None else load_dialect())
        self.scenario = scenario
        self.clock = clock
        if fusion_params is None:
            fusion_params = FusionParams.from_scenario(scenario) if scenario is not None \
                else FusionParams()
        self.spray_range_m = DEFAULT_SPRAY_RANGE_M
        if scenario is not None:
            from vehicle_sim.scenario.models import PhysicsParams
            self.spray_range_m = float(PhysicsParams.from_scenario(scenario).spray_range_m)
        # water sources, battery bases, tank/battery capacities and wind from the scenario's
        # [water] / [battery] / [wind] tables (None without a scenario; see gcs/resources.py)
        self.resources = resource_view(scenario)
        self.fleet = Fleet()
        self.fires = FireFusion(fusion_params)
        self.link = UdpLink(self.dialect, listen, targets) if listen is not None else None
        self.tlog = TlogWriter(tlog_path) if tlog_path is not None else None
        self.started = clock()
        self.started_unix = time.time()
        self.messages = 0
        self.ignored = 0
        self.undecoded: dict[int, int] = {}        # message id -> frames no dialect here defines
        self._src_sysid: dict[tuple, int] = {}
        self.truth_out: dict[int, tuple[float, float]] = {}   # fire id -> (out time s, peak m^2)
        self._next_check = 0.0
        self._streams_asked: dict[tuple, float] = {}     # source -> when streams were last asked
        self._first_heard: dict[tuple, float] = {}       # source -> its first HEARTBEAT
        self._streaming: dict[tuple, float] = {}         # source -> last non-HEARTBEAT frame
        self.closed = False

    @property
    def address(self) -> tuple[str, int] | None:
        return None if self.link is None else self.link.address

    # -- input -----------------------------------------------------------------------------
    def poll(self, timeout: float = 0.0) -> int:
        """Knock (connect mode), read what arrived within ``timeout`` s, account it; returns
        the number of valid frames handled."""
        if self.link is None or self.closed:
            return 0
        now = self.clock()
        self.link.knock(now)
        got = self.link.poll(timeout)
        now = self.clock()
        for r in got:
            self.handle(r.msg, r.src, now=now, frame=r.frame, t_unix=r.t_unix_s)
        if now >= self._next_check:
            self._next_check = now + CHECK_OUT_EVERY_S
            self.check_out(now)
        return len(got)

    def handle(self, msg, src=None, *, now: float | None = None, frame: bytes | None = None,
               t_unix: float | None = None) -> None:
        """Account one decoded message (from the link, or fed directly)."""
        now = self.clock() if now is None else now
        self.messages += 1
        if self.tlog is not None:
            self.tlog.write(frame if frame is not None else bytes(msg.get_msgbuf()), t_unix)
        if msg.get_type() == UNDECODED:        # a valid frame of an id none of our dialects has
            self.undecoded[msg.msgid] = self.undecoded.get(msg.msgid, 0) + 1
        v = self.fleet.update(msg, now, src)
        if v is None:
            self.ignored += 1
            return
        if msg.get_type() == "LOCAL_POSITION_NED" and msg.get_srcComponent() == 1:
            # The fire-out rule counts sim seconds of silence near a fire, so it is applied at
            # every position a vehicle reports, not only at the wall-clock check of poll(): in
            # lockstep (or on a loaded machine) one poll can carry many sim seconds, in which a
            # quencher may stay silent near the fire for miss_s and then fly away.
            self.fires.check_out((v,))
        if src is not None and msg.get_srcComponent() == 1:
            self._src_sysid[src] = v.sysid
            if msg.get_type() != "HEARTBEAT":
                self._streaming[src] = now
            elif msg.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
                self._ask_streams(src, v.sysid, now)
        name = msg.get_type()
        if name == "FIRE_REPORT":    # the autopilot's (our simulator) or a companion's (191)
            t = msg.time_boot_ms / 1000.0
            if msg.flags & 1:
                v.fire_detected_at, v.fire_distance_m, v.fire_id = t, float(msg.distance), int(msg.fire_id)
            self.fires.report(v.sysid, msg, t)
        elif name == "FIRE_OUT":      # the world's truth, as the STATUSTEXT below: scoring only
            self.truth_out.setdefault(int(msg.fire_id), (msg.out_time_ms / 1000.0, float(msg.peak_area)))
        elif name == "STATUSTEXT" and v.last_text.startswith("FIRE "):
            mt = TRUTH_OUT_RE.match(v.last_text)
            if mt:
                try:
                    self.truth_out[int(mt.group(1))] = (float(mt.group(2)), float(mt.group(3)))
                except ValueError:
                    pass

    def _ask_streams(self, src, sysid: int, now: float) -> None:
        """An ArduPilot vehicle heard only by its HEARTBEAT: ask it for its streams."""
        first = self._first_heard.setdefault(src, now)
        if self.link is None or now - first < STREAM_WAIT_S or \
                now - self._streaming.get(src, -math.inf) < STREAM_ASK_EVERY_S:
            return
        if now - self._streams_asked.get(src, -math.inf) < STREAM_ASK_EVERY_S:
            return
        self._streams_asked[src] = now
        self.link.send_to(self.link.mav.request_data_stream_encode(
            sysid, 1, MAV_DATA_STREAM_ALL, ARDUPILOT_STREAM_HZ, 1), src)

    def check_out(self, now: float | None = None) -> list:
        now = self.clock() if now is None else now
        live = [v for v in self.fleet if not v.link_lost(now)]
        return self.fires.check_out(live)

    # -- views -----------------------------------------------------------------------------
    def _bad_by_sysid(self) -> dict[int, int]:
        out: dict[int, int] = {}
        if self.link is None:
            return out
        for addr, n in self.link.bad_by_source().items():
            sid = self._src_sysid.get(addr)
            if sid is not None:
                out[sid] = out.get(sid, 0) + n
        return out

    def fleet_rows(self, now: float | None = None) -> list[dict]:
        now = self.clock() if now is None else now
        bad = self._bad_by_sysid()
        rows = []
        res = self.resources
        for v in self.fleet:
            v.rx_bad = bad.get(v.sysid, 0)
            row = v.as_dict(now, self.spray_range_m)
            row["water_kg"] = None if res is None else res.water_kg(v.water_pct)
            row["battery_wh"] = None if res is None else res.battery_wh(v.battery_pct)
            rows.append(row)
        return rows

    def sim_time(self) -> float | None:
        times = [v.sim_time_s for v in self.fleet if v.sim_time_s is not None]
        return max(times) if times else None

    def metrics(self, now: float | None = None) -> dict:
        now = self.clock() if now is None else now
        return mission_metrics(self.fleet, self.fires, now, self.scenario, self.spray_range_m)

    def fire_rows(self) -> list[dict]:
        times = [v.sim_time_s for v in self.fleet if v.sim_time_s is not None]
        rows = fire_rows(self.fires, self.scenario, max(times) if times else None,
                         self.fleet.mission_start_s)
        for r in rows:                       # shared ground truth: scores only
            truth = self.truth_out.get(r["index"])
            if truth is not None:
                r["truth_extinction_time_s"], r["truth_burnt_area_m2"] = truth
        return rows

    def link_stats(self) -> dict:
        d = {"messages": self.messages, "ignored": self.ignored,
             "undecoded": sum(self.undecoded.values()),
             "undecoded_by_id": {str(k): n for k, n in sorted(self.undecoded.items())},
             "uptime_s": round(self.clock() - self.started, 3)}
        if self.link is not None:
            d.update(listen=f"{self.link.address[0]}:{self.link.address[1]}",
                     datagrams=self.link.datagrams, frames=self.link.frames, bad=self.link.bad,
                     sources=len(self.link.sources), knock_targets=len(self.link.targets),
                     sent=self.link._out.sent, bad_by_kind=self.link.bad_kinds(),
                     signing=self.link.signing is not None)
        if self.tlog is not None:
            d.update(tlog=str(self.tlog.path), tlog_records=self.tlog.records)
        return d

    def summary(self, now: float | None = None) -> dict:
        """The end-of-run JSON: the metrics at top level in ``swarmfire run --json``'s names,
        then ``fires`` (runner's FireResult names + the estimate), ``fleet``, ``gcs``."""
        now = self.clock() if now is None else now
        m = self.metrics(now)
        out = {
            "schema": f"swarmfire.gcs.summary/{SUMMARY_SCHEMA_VERSION}",
            "scenario": None if self.scenario is None else self.scenario.name,
            "completed": m["completed"],
            "detection_time_s": m["detection_time_s"],
            "mission_time_s": m["mission_time_s"],
            "fer": m["fer"],
            "fer_basis": m["fer_basis"],
            "burnt_area_m2": m["burnt_area_m2"],
            "initial_area_m2": m["initial_area_m2"],
            "sim_time_s": m["sim_time_s"],
            "fires": self.fire_rows(),
            "metrics": m,
            "fleet": self.fleet_rows(now),
            "gcs": self.link_stats(),
        }
        if self.resources is not None and not self.resources.empty:
            out["resources"] = self.resources.as_dict(self.sim_time())
        return out

    def table(self, now: float | None = None, max_rows: int = 20) -> str:
        """A compact text view: one metrics line, the fires, then the vehicles (links lost or
        lossy first, at most ``max_rows``)."""
        now = self.clock() if now is None else now
        m = self.metrics(now)
        st = m["sim_time_s"]
        phases = " ".join(f"{k}={v}" for k, v in m["vehicles_by_phase"].items()) or "-"
        lines = [
            f"[gcs] t_sim={_f(st, 1)}s up={now - self.started:.1f}s vehicles={m['vehicles_connected']}"
            f"/{m['vehicles']} msgs={self.messages} bad={self.link.bad if self.link else 0} | "
            f"fires det={m['fires_detected']} mitig={m['fires_under_mitigation']} "
            f"remain={m['fires_remaining']} | swarms search={_f(m['swarms_searching'])} "
            f"quench={_f(m['swarms_quenching'])} | {phases}",
            f"      detection={_f(m['detection_time_s'], 1)}s mission={_f(m['mission_time_s'], 1)}s "
            f"FER={_f(m['fer'], 3)} ({m['fer_basis']}) burnt={_f(m['burnt_area_m2'], 0)}m2",
        ]
        res = self.resources if self.resources is not None and not self.resources.empty else None
        if res is not None:
            lines.extend(res.lines(st))
        for f in self.fires.detected():
            c, ax = f.centre_ne, f.axes
            lines.append(
                f"  fire {f.fire_id}: N{c[0]:8.1f} E{c[1]:8.1f} a{ax[0]:6.1f} b{ax[1]:6.1f} "
                f"area={f.area_m2:9.0f} peak={f.peak_area_m2:9.0f} reporters={len(f.reporters)} "
                f"first={_f(f.first_detection_s, 1)} {'OUT@' + _f(f.out_time_s, 1) if f.out else 'burning'}")
        rows = list(self.fleet)
        rows.sort(key=lambda v: (not v.link_lost(now), -v.loss_ratio, v.sysid))
        show_kg = res is not None and res.tank_capacity_kg is not None
        if rows:
            lines.append("  sys mode          arm phase        north    east   alt  bat wat  hb_age lost   rx"
                         + ("  water_kg" if show_kg else ""))
        for v in rows[:max_rows]:
            age = v.heartbeat_age(now)
            kg = f" {_f(res.water_kg(v.water_pct), 1):>9s}" if show_kg else ""
            lines.append(
                f"  {v.sysid:3d} {v.mode[:13]:13s} {'A' if v.armed else '-'}   "
                f"{v.phase(now, self.spray_range_m):11s} {_f(v.north_m, 0):>7s} {_f(v.east_m, 0):>7s} "
                f"{_f(None if v.down_m is None else -v.down_m, 0):>5s} {_f(v.battery_pct):>4s} "
                f"{_f(v.water_pct):>3s} {_f(age, 1):>6s} {v.lost:4d} {v.rx_packets:5d}{kg}")
        if len(rows) > max_rows:
            lines.append(f"  ... {len(rows) - max_rows} more vehicles")
        return "\n".join(lines)

    # -- shutdown --------------------------------------------------------------------------
    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        if self.tlog is not None:
            self.tlog.close()
        if self.link is not None:
            self.link.close()

    def __enter__(self) -> "GroundStation":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _f(x, nd: int = 0) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{nd}f}" if isinstance(x, float) or nd else str(x)
