"""ArduPilot-autotest-style helpers for the SITL tests: a raw ground-station link on the swarmfire
dialect and waits bounded both in sim time (from the vehicle's own time_boot_ms) and wall time.

No helper sleeps for a length a test depends on: every wait polls the socket until a condition
holds or a bound runs out, then fails with what it was waiting for.
"""
from __future__ import annotations

import math
import socket
import subprocess
import sys
import time

from vehicle_sim.cli.sim import PORT_CLASH      # what a child says of a taken port
from vehicle_sim.protocol import load_dialect, port_of
from vehicle_sim.scenario import load_scenario, parse_scenario
from vehicle_sim.sitl import Sim
from vehicle_sim.testing.ports import on_free_block

ACCEPTED, TEMP_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
OFFBOARD, HOLD = 393216, 50593792
NAN = float("nan")


def small_scenario(fires=((300.0, 300.0, 50.0, 50.0),), width=2000.0, height=2000.0, **tables):
    """The paper's scenario shrunk to a small area with the given fires (x, y, a, b)."""
    base = load_scenario()
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.data.items()}
    data["area"].update(width_m=width, height_m=height)
    data["fires"] = [dict(x_m=x, y_m=y, a_m=a, b_m=b) for x, y, a, b in fires]
    for table, values in tables.items():
        data.setdefault(table, {}).update(values)
    return parse_scenario(data, "tests (small scenario)")


def start_sim(scenario=None, n=1, tries=40, **kw) -> Sim:
    """A started Sim on a free block of ports (leased: parallel test runs never collide)."""
    scenario = scenario if scenario is not None else load_scenario()
    return on_free_block(n, lambda base: Sim(scenario, n, base_port=base, **kw).start(), tries)


class WaitTimeout(AssertionError):
    pass


class Gcs:
    """A ground station talking to one vehicle (sysid 255, component 190)."""

    def __init__(self, sim: Sim, instance: int = 0, sysid: int = 255, dialect=None):
        self.dialect = dialect or load_dialect()
        self.port = port_of(instance, sim.base_port)
        self.target = instance + 1
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.01)
        self.mav = self.dialect.MAVLink(self, srcSystem=sysid, srcComponent=190)
        self.parser = self.dialect.MAVLink(None)
        self.parser.robust_parsing = True
        self.sim_time_s = 0.0
        self.last = {}
        self.texts: list[str] = []      # every STATUSTEXT seen, in order
        self._backlog: list = []        # frames of the last datagram not looked at yet

    # file-like for the encoder
    def write(self, buf: bytes) -> None:
        self.sock.sendto(buf, ("127.0.0.1", self.port))

    def close(self) -> None:
        self.sock.close()

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, ("127.0.0.1", self.port))

    def drain(self) -> None:
        """Read and drop everything queued (a link not read for a while is full of old frames)."""
        self._backlog = []
        self.sock.setblocking(False)
        try:
            for _ in range(100_000):
                self.poll()
        except OSError:
            pass
        finally:
            self.sock.settimeout(0.01)

    def poll(self) -> list:
        try:
            data, _ = self.sock.recvfrom(65536)
        except (socket.timeout, BlockingIOError):
            if self.sock.gettimeout() == 0.0:
                raise
            return []
        msgs = [m for m in (self.parser.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"]
        for m in msgs:
            tb = getattr(m, "time_boot_ms", None)
            if tb is not None:
                self.sim_time_s = max(self.sim_time_s, tb / 1000.0)
            self.last[m.get_type()] = m
            if m.get_type() == "STATUSTEXT":
                self.texts.append(m.text)
        return msgs

    # -- waits -----------------------------------------------------------------------------
    def wait(self, types, cond=lambda m: True, *, sim_s: float = 60.0, wall_s: float = 10.0,
             every=None, every_wall_s: float = 0.01, what: str = ""):
        """First message of ``types`` satisfying ``cond``, bounded in sim and wall time.
        ``every()`` is called each ``every_wall_s`` wall seconds (to stream setpoints)."""
        types = {types} if isinstance(types, str) else set(types)
        wall0, sim0 = time.monotonic(), self.sim_time_s
        next_every = 0.0
        for _ in range(1_000_000):
            now = time.monotonic()
            if every is not None and now >= next_every:
                every()
                next_every = now + every_wall_s
            msgs, self._backlog = (self._backlog or self.poll()), []
            for i, m in enumerate(msgs):     # a datagram may carry several frames (batched)
                if m.get_type() in types and cond(m):
                    self._backlog = msgs[i + 1:]
                    return m
            if now - wall0 > wall_s or self.sim_time_s - sim0 > sim_s:
                break
        raise WaitTimeout(f"timed out waiting for {what or types} "
                          f"(wall {time.monotonic() - wall0:.1f}s, sim {self.sim_time_s - sim0:.1f}s)")

    def wait_heartbeat(self, **kw):
        """The vehicle's HEARTBEAT (ours sent every 0.5 s wall so it knows where to reply).
        Bounded by wall time: at a high speed-up 60 sim s are only a few wall seconds."""
        self.mav.heartbeat_send(6, 8, 0, 0, 4)
        return self.wait("HEARTBEAT", lambda m: m.get_srcSystem() == self.target,
                         every=lambda: self.mav.heartbeat_send(6, 8, 0, 0, 4),
                         every_wall_s=0.5, what="HEARTBEAT", **({"sim_s": 600.0} | kw))

    def wait_statustext(self, text: str, *, seen_ok: bool = False, **kw):
        """Next STATUSTEXT containing ``text`` (or, with ``seen_ok``, one already received)."""
        if seen_ok:
            for t in self.texts:
                if text in t:
                    return t
        return self.wait("STATUSTEXT", lambda m: text in m.text, what=f"STATUSTEXT {text!r}", **kw)

    def run_cmd(self, command: int, p1=0.0, p2=0.0, p3=0.0, p4=0.0, p5=0.0, p6=0.0, p7=0.0,
                *, want=ACCEPTED, target=None, attempts: int = 1, **kw):
        """COMMAND_LONG and assert its COMMAND_ACK result (ArduPilot autotest's run_cmd).

        ``attempts`` > 1 resends the command (confirmation 0, 1, ...) when no ACK comes within
        the wait, as MAVSDK and QGC do (3 tries): over UDP the kernel may drop a datagram."""
        self.drain()
        for attempt in range(attempts):
            self.mav.command_long_send(self.target if target is None else target, 1, command,
                                       attempt, p1, p2, p3, p4, p5, p6, p7)
            try:
                ack = self.wait("COMMAND_ACK", lambda m: m.command == command,
                                what=f"ACK of {command}", **({"wall_s": 3.0} | kw))
                break
            except WaitTimeout:
                if attempt == attempts - 1:
                    raise
        assert ack.result == want, f"command {command}: result {ack.result}, wanted {want}"
        return ack

    def change_mode(self, custom_mode: int, *, want=ACCEPTED, **kw):
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        self.run_cmd(176, 1, main, sub, want=want)
        if want == ACCEPTED:
            self.wait("HEARTBEAT", lambda m: m.custom_mode == custom_mode, what="mode", **kw)

    def set_offboard_timeout(self, seconds: float) -> None:
        """COM_OF_LOSS_T for tests that are not about the failsafe: a client streaming in wall
        time on a loaded machine (the GIL is shared with the in-process simulator) can leave sim
        gaps longer than PX4's 1 s default at a speed-up."""
        self.drain()
        self.mav.param_set_send(self.target, 1, b"COM_OF_LOSS_T", float(seconds), 9)
        self.wait("PARAM_VALUE", lambda m: m.param_id == "COM_OF_LOSS_T"
                  and abs(m.param_value - seconds) < 1e-6, what="COM_OF_LOSS_T set")

    def arm(self, **kw):
        self.run_cmd(400, 1, **kw)
        return self.wait("HEARTBEAT", lambda m: m.base_mode & 128, what="armed")

    def disarm(self, **kw):
        return self.run_cmd(400, 0, **kw)

    def takeoff(self, alt_amsl=NAN, **kw):
        self.run_cmd(22, p7=alt_amsl)
        return self.wait_statustext("Takeoff complete", **({"sim_s": 60} | kw))

    def setpoint(self, x=0.0, y=0.0, z=0.0, vx=0.0, vy=0.0, vz=0.0, yaw=0.0, *, mask=0x09F8,
                 frame=1):
        self.mav.set_position_target_local_ned_send(0, self.target, 1, frame, mask, x, y, z,
                                                    vx, vy, vz, 0, 0, 0, yaw, 0)

    def position(self, **kw):
        return self.wait("LOCAL_POSITION_NED", what="LOCAL_POSITION_NED", **kw)


def hypot(a, b) -> float:
    return math.hypot(a, b)


def swarmfire_process(*args, **kw) -> subprocess.Popen:
    """``swarmfire ARGS`` as a child process, its stdout and stderr merged into one text pipe."""
    return subprocess.Popen([sys.executable, "-m", "mission.cli", *args], text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, **kw)


def wait_line(proc, needle: str, wall_s: float = 30.0) -> str:
    """Read ``proc``'s output until a line holds ``needle`` (bounded in wall time and by the end
    of the output); the text read so far, or AssertionError with its last 2000 characters."""
    deadline = time.monotonic() + wall_s
    seen = []
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        seen.append(line)
        if needle in line:
            return "".join(seen)
    raise AssertionError(f"no {needle!r} in: {''.join(seen)[-2000:]}")




def sim_process(n: int, *args, ready_wall_s: float = 60.0, tries: int = 5, more=lambda base: [],
                **kw) -> tuple[subprocess.Popen, int, str]:
    """``swarmfire sim --vehicles N --base-port B ARGS MORE(B)`` on a free block B, up to its
    ready line: (the process, B, its output so far).

    Another test worker can bind a port of the block between ``free_udp_block``'s probe and the
    child's own bind (the child imports for seconds first; a 250-port block made this a CI
    failure).  The child then says so and exits, and a new block is drawn, at most ``tries``
    times, as ``vehicle_sim.testing.Fleet`` does."""
    from vehicle_sim.testing.ports import free_udp_block
    for attempt in range(tries):
        base = free_udp_block(n)
        proc = swarmfire_process("sim", "--vehicles", str(n), "--base-port", str(base), *args,
                                 *more(base), **kw)
        try:
            return proc, base, wait_line(proc, "Ctrl-C to stop.", ready_wall_s)
        except AssertionError as exc:
            proc.kill()
            proc.communicate()              # reaps it and closes the pipe
            if attempt == tries - 1 or PORT_CLASH not in str(exc):
                raise
    raise AssertionError("unreachable")
