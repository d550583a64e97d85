"""Live benchmark: paced skin frames on a bus → the gateway process → a Zenoh subscriber,
at each load beside its floor.

Per load (fingers × sample rate), the same paced sender (:mod:`.pacer`, its own process):

1. **the gateway**: ``seaskin-gateway run`` (pinned to one core; Zenoh client of a router
   in its own process, MAVLink on, no dive log) and a Zenoh subscriber here. Its CPU
   share (utime+stime from ``/proc`` over the streaming interval), resident memory,
   wrenches delivered, latency inside it (a wrench's ``t_pub`` − ``t``, the bus time of
   its sample's first frame: both wall clock on ``remote`` and SocketCAN), end to end
   (arrival here − the sample's last frame leaving the sender) and its health's turns;
2. **the floor** (:mod:`.floor`): a process pinned as the gateway is, reading the same
   frames through the same intake and coalescing (:class:`~..coalesce.Coalescer` at the same budget,
   deciding with the gateway's median turn cost, and as if under backlog where most of
   the gateway's turns found one), and running one inference a turn, of an
   image for every sample the turn completed, nothing else: the least a Python gateway
   on this bus and model must do at the same coalescing;
3. **the publication floor** (:mod:`.floor` with ``--publish``): the floor plus every
   sample's Zenoh publications (wrench, taxels, thinned grip, the ROS 2 wrench with its
   attachment) through the gateway's own sinks' publishers on one session, the payloads
   built once at start, and a subscriber here as in the gateway's pass: the least a
   gateway that publishes every sample on Zenoh must do.

The gateway runs the demo's config (``data/demo.toml``: the grip stage and its advising
assist, the ROS 2 publisher, its filter and baseline) with the bench's bus, fingers,
model, Zenoh router and MAVLink port.

The bus is ``remote`` (a python-can-remote server on a virtual bus, spawned here; the
dev extra) or SocketCAN (``seaskin_socketcan`` reads, python-can's ``socketcan`` sends;
on the vehicle, nothing else to install). :func:`intake_cost` compares python-can's
public ``recv`` with the gateway's intake on the same paced frames.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core import schema
from ..core.errors import SeaskinError
from ..intake import open_intake
from ..ports import free_ports
from ..zenoh_conf import client_settings

SETTLE_S = 1.5  # a wait for in-flight wrenches (no completion event crosses processes)


@dataclass(frozen=True)
class Load:
    fingers: int
    rate_hz: float

    @property
    def frames_per_s(self) -> float:
        return self.fingers * self.rate_hz * 4

    def __str__(self) -> str:
        return f"{self.fingers} finger{'s' if self.fingers > 1 else ''} × {self.rate_hz:g} Hz"


@dataclass(frozen=True)
class Transport:
    """How the bench reaches the bus: ``interface`` the gateway and the floor read with,
    ``public`` python-can's own reader of it, ``sender`` the pacer's."""

    interface: str
    channel: str
    public: str
    sender: str


@dataclass(frozen=True)
class GatewayRun:
    cpu_share: float  # of one core
    rss_mb: float
    peak_rss_mb: float
    received: float  # share of samples whose wrench arrived
    inner_p50_ms: float  # t_pub − t
    inner_p99_ms: float
    e2e_p50_ms: float  # the sample's last frame sent → the wrench here
    e2e_p99_ms: float
    turns_per_s: float  # the health's, median over full-rate periods
    frames_p50: float
    frames_p99: float
    coalesce_p99_ms: float
    cost_p50_ms: float
    busy: float  # share of turns that found a backlog
    published: int  # the gateway's counters at the end (its last health)
    dropped: int


@dataclass(frozen=True)
class FloorRun:
    cpu_share: float
    turns_per_s: float
    frames_p50: float
    puts: int = -1  # the publication floor's Zenoh puts (-1: the plain floor)
    received: float = float("nan")  # … the share of its wrenches that arrived here


@dataclass(frozen=True)
class LoadFigures:
    load: Load
    gateway: GatewayRun
    floor: FloorRun
    pub_floor: FloorRun | None = None

    @property
    def ratio(self) -> float:
        return self.gateway.cpu_share / self.floor.cpu_share

    @property
    def pub_ratio(self) -> float:
        return (self.gateway.cpu_share / self.pub_floor.cpu_share
                if self.pub_floor is not None else float("nan"))


def _wait_port(port: int, proc: subprocess.Popen[Any], timeout: float = 30.0) -> None:
    import socket

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise SeaskinError(f"{proc.args!r} exited before opening port {port}")
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)  # polling a port: there is no event to await
    raise SeaskinError(f"port {port} did not open within {timeout:g} s")


def _wait_line(proc: subprocess.Popen[str], needle: str, timeout: float) -> None:
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            raise SeaskinError(f"{proc.args!r} exited before printing {needle!r}")
        if needle in line:
            return
    raise SeaskinError(f"no {needle!r} from {proc.args!r} within {timeout:g} s")


def _stop(proc: subprocess.Popen[Any]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def _stat_cpu_s(stat: Path) -> float:
    """utime + stime (s) from a /proc …/stat file (a process's or one thread's)."""
    fields = stat.read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _cpu_s(pid: int) -> float:
    return _stat_cpu_s(Path(f"/proc/{pid}/stat"))


def _median(values: list[float]) -> float:
    return float(np.median(values)) if values else float("nan")


def _mem_mb(pid: int) -> tuple[float, float]:
    rss = hwm = 0.0
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            rss = int(line.split()[1]) / 1024
        elif line.startswith("VmHWM:"):
            hwm = int(line.split()[1]) / 1024
    return rss, hwm


def _pacer(bus: Transport, load: Load, seconds: float, out: Path) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "seaskin_gateway.bench.pacer",
                             "--interface", bus.sender, "--channel", bus.channel,
                             "--nodes", str(load.fingers), "--rate", str(load.rate_hz),
                             "--seconds", str(seconds), "--out", str(out)],
                            stdout=subprocess.PIPE, text=True)


def match_latency(sends: Any, rx_node: np.ndarray, rx_seq: np.ndarray,
                  rx_t: np.ndarray) -> np.ndarray:
    """Per received sample: rx time − the latest send of that (node, seq) before it (s)."""
    key_s = sends["node"] * 256 + sends["seq"]
    t_s = sends["t_last"]
    out = np.full(rx_t.shape[0], np.nan)
    key_r = rx_node * 256 + rx_seq
    for k in np.unique(key_r):
        ts = np.sort(t_s[key_s == k])
        sel = np.flatnonzero(key_r == k)
        i = np.searchsorted(ts, rx_t[sel], side="right") - 1
        ok = i >= 0
        out[sel[ok]] = rx_t[sel[ok]] - ts[i[ok]]
    return out


_OWN_TABLES = ("gateway", "bus", "finger", "model", "zenoh", "mavlink")  # the bench's


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise SeaskinError(f"the demo's config has a value the bench cannot copy: {v!r}")


def _demo_tables(overrides: dict[str, dict[str, Any]]) -> str:
    """The demo config's tables but the bench's own, ``overrides`` merged in, as TOML."""
    import tomllib

    from ..config_files import demo_config_path

    demo = tomllib.loads(demo_config_path().read_text())
    tables = {k: dict(v) for k, v in demo.items()
              if k not in _OWN_TABLES and isinstance(v, dict)}
    for k, v in overrides.items():
        tables.setdefault(k, {}).update(v)
    return "".join(f"[{name}]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in t.items())
                   for name, t in tables.items())


def _gateway_config(tmp: Path, bus: Transport, router: str, load: Load, model: Path,
                    mav_port: int, budget_ms: float) -> Path:
    fingers = "".join(f'[[finger]]\nname = "f{n}"\nnode = {n}\n' for n in range(load.fingers))
    cfg = tmp / "bench.toml"
    cfg.write_text(f'[gateway]\nvehicle = "bench"\n[bus]\ninterface = "{bus.interface}"\n'
                   f'channel = "{bus.channel}"\nmax_coalesce_ms = {budget_ms}\n'
                   f'{fingers}[model]\npath = "{model}"\n'
                   f'[zenoh]\nmode = "client"\n'
                   f'connect = ["{router}"]\n[mavlink]\nurl = "udpout:127.0.0.1:{mav_port}"\n'
                   + _demo_tables({"filter": {"rate_hz": load.rate_hz}}))
    return cfg


def _pct(x: np.ndarray, q: float) -> float:
    return float(np.percentile(x, q)) if x.size else float("nan")


def gateway_run(*, gateway: str, tmp: Path, bus: Transport, router: str, load: Load,
                model: Path, mav_port: int, budget_ms: float, seconds: float,
                pin_core: int | None) -> GatewayRun:
    """Start the gateway (a Zenoh client of ``router``), stream, measure, stop it."""
    cfg = _gateway_config(tmp, bus, router, load, model, mav_port, budget_ms)
    # taskset before exec: every thread it starts (Zenoh's, ORT's) inherits the core
    pin = [] if pin_core is None else ["taskset", "-c", str(pin_core)]
    procs: list[subprocess.Popen[Any]] = []
    try:
        gw = subprocess.Popen([*pin, gateway, "-q", "run", "--config", str(cfg)],
                              stdout=subprocess.PIPE, text=True)
        procs.append(gw)
        _wait_line(gw, "seaskin-gateway: running", 60)
        session = client_settings([router]).open()
        raw: list[tuple[bytes, float]] = []  # parsed after the run: the harness's
        # CPU competes with the gateway on this machine, so it does the least it can

        def on_sample(sample: Any) -> None:
            raw.append((sample.payload.to_bytes(), time.time()))  # list.append: atomic

        sub = session.declare_subscriber("seaskin/bench/gripper/*/wrench", on_sample)
        healths: list[dict[str, Any]] = []
        hsub = session.declare_subscriber(
            "seaskin/bench/gateway/health",
            lambda sample: healths.append(schema.loads(sample.payload.to_bytes())))
        deadline = time.monotonic() + 10
        while not healths and time.monotonic() < deadline:
            time.sleep(0.05)  # the first health: the route to this subscriber is up
        out = tmp / "gateway.npz"
        pacer = _pacer(bus, load, seconds, out)
        procs.append(pacer)
        _wait_line(pacer, "pacer: streaming", 120)
        cpu0, w0 = _cpu_s(gw.pid), time.monotonic()
        _wait_line(pacer, "pacer: done", seconds * 3 + 60)
        cpu1, w1 = _cpu_s(gw.pid), time.monotonic()
        rss, hwm = _mem_mb(gw.pid)
        pacer.wait(30)
        sends = np.load(out)
        n_sent = int(sends["t_last"].shape[0])
        deadline = time.monotonic() + SETTLE_S
        while len(raw) < n_sent and time.monotonic() < deadline:
            time.sleep(0.05)  # in-flight wrenches
        seen = len(healths)
        deadline = time.monotonic() + 2.0  # one more health: its counters cover the run
        while len(healths) <= seen and time.monotonic() < deadline:
            time.sleep(0.05)
        sub.undeclare()
        hsub.undeclare()
        session.close()
    finally:
        for p in reversed(procs):
            _stop(p)
    parsed = [(schema.loads(b), rx) for b, rx in list(raw)]
    inner = np.array([p["t_pub"] - p["t"] for p, _ in parsed]) * 1e3
    a = np.array([(p["node"], p["seq"], rx) for p, rx in parsed]) if parsed \
        else np.zeros((0, 3))
    # a wrench can arrive before the sender, preempted after its send, took its time:
    # such a wrench counts as delivered but has no end-to-end latency
    lat = match_latency(sends, a[:, 0].astype(int), a[:, 1].astype(int), a[:, 2])
    e2e = lat[np.isfinite(lat)] * 1e3
    # health periods while streaming (at least half the rate; all with turns if none is)
    streaming = [h for h in healths if h.get("turns")]
    full = [h["turns"] for h in streaming
            if h.get("rates_hz", {}).get("samples", 0.0) >= 0.5 * load.fingers * load.rate_hz]
    full = full or [h["turns"] for h in streaming]
    last = healths[-1]["counters"] if healths else {}
    return GatewayRun(
        cpu_share=(cpu1 - cpu0) / max(1e-9, w1 - w0), rss_mb=rss, peak_rss_mb=hwm,
        received=len(parsed) / max(1, n_sent), inner_p50_ms=_pct(inner, 50),
        inner_p99_ms=_pct(inner, 99), e2e_p50_ms=_pct(e2e, 50), e2e_p99_ms=_pct(e2e, 99),
        turns_per_s=_median([t["per_s"] for t in full]),
        frames_p50=_median([t["frames_p50"] for t in full]),
        frames_p99=_median([t["frames_p99"] for t in full]),
        coalesce_p99_ms=_median([t["coalesce_ms_p99"] for t in full]),
        cost_p50_ms=_median([t["cost_ms_p50"] for t in full]),
        busy=_median([t["busy"] for t in full]),
        published=int(last.get("published", -1)), dropped=int(last.get("dropped", -1)))


def _paced_reader(bus: Transport, load: Load, seconds: float, tmp: Path,
                  pin_core: int | None, interface: str,
                  read: Callable[[Any], Callable[[], int]],
                  ) -> tuple[float, float, int, float]:
    """A thread here (on ``pin_core``) reading the paced frames off ``interface`` with
    ``read(bus)`` (a call → frames taken) while the pacer streams: its CPU share over the
    streaming interval, turns per second (calls that took frames), frames taken, and the
    interval (s)."""
    import can

    rx = can.Bus(interface=interface, channel=bus.channel)
    streaming, done, stop = threading.Event(), threading.Event(), threading.Event()
    figures: list[float] = []

    def run() -> None:
        if pin_core is not None:  # where the gateway runs (0: this thread only)
            os.sched_setaffinity(0, {pin_core})
        take = read(rx)
        frames = turns = 0
        c0 = w0 = None
        while not stop.is_set():
            if c0 is None and streaming.is_set():
                c0, w0, frames, turns = time.thread_time(), time.monotonic(), 0, 0
            if c0 is not None and w0 is not None and done.is_set():
                wall = time.monotonic() - w0
                figures.extend([(time.thread_time() - c0) / wall, turns / wall, frames, wall])
                c0 = None
            n = take()
            frames += n
            turns += n > 0

    th = threading.Thread(target=run, daemon=True)
    th.start()
    p = _pacer(bus, load, seconds, tmp / "reader.npz")
    try:
        _wait_line(p, "pacer: streaming", 120)
        streaming.set()
        _wait_line(p, "pacer: done", seconds * 3 + 60)
        done.set()
        p.wait(30)
        deadline = time.monotonic() + 5
        while not figures and time.monotonic() < deadline:
            time.sleep(0.01)  # the reader's next turn records them
    finally:
        stop.set()
        th.join(5)
        rx.shutdown()
        _stop(p)
    if not figures:
        raise SeaskinError("the reader thread took no figures")
    return figures[0], figures[1], int(figures[2]), figures[3]


def floor_run(*, bus: Transport, load: Load, model: Path, seconds: float, tmp: Path,
              pin_core: int | None, budget_ms: float, cost_hint_s: float,
              busy_hint: bool, publish: tuple[Path, str] | None = None) -> FloorRun:
    """The floor (:mod:`.floor`) in a process of its own, pinned as the gateway is: the
    same intake and coalescing (deciding with the gateway's turn cost and backlog), one
    inference a turn, nothing else; its CPU measured as the gateway's. ``publish``: (the
    gateway's config, its router): the publication floor, its wrench keys subscribed to
    here as in :func:`gateway_run`."""
    pin = [] if pin_core is None else ["taskset", "-c", str(pin_core)]
    out = tmp / "floor.npz"
    procs: list[subprocess.Popen[Any]] = []
    session = None
    got = [0]
    extra = [] if publish is None else ["--publish", str(publish[0])]
    try:
        if publish is not None:
            session = client_settings([publish[1]]).open()
            session.declare_subscriber("seaskin/bench/gripper/*/wrench",
                                       lambda sample: got.__setitem__(0, got[0] + 1))
        fl = subprocess.Popen([*pin, sys.executable, "-m", "seaskin_gateway.bench.floor",
                               "--interface", bus.interface, "--channel", bus.channel,
                               "--fingers", str(load.fingers), "--model", str(model),
                               "--budget-ms", str(budget_ms), "--cost-hint-s", str(cost_hint_s),
                               "--busy-hint", str(int(busy_hint)), "--out", str(out), *extra],
                              stdout=subprocess.PIPE, text=True)
        procs.append(fl)
        _wait_line(fl, "floor: ready", 60)
        if publish is not None:
            time.sleep(0.5)  # the subscriber's route to the new publishers (no event)
        pacer = _pacer(bus, load, seconds, tmp / "floor-sends.npz")
        procs.append(pacer)
        _wait_line(pacer, "pacer: streaming", 120)
        cpu0, w0 = _cpu_s(fl.pid), time.monotonic()
        _wait_line(pacer, "pacer: done", seconds * 3 + 60)
        cpu1, w1 = _cpu_s(fl.pid), time.monotonic()
        pacer.wait(30)
        n_sent = int(np.load(tmp / "floor-sends.npz")["t_last"].shape[0])
        deadline = time.monotonic() + SETTLE_S
        while publish is not None and got[0] < n_sent and time.monotonic() < deadline:
            time.sleep(0.05)  # in-flight wrenches
    finally:
        for p in reversed(procs):
            _stop(p)
        if session is not None:
            session.close()
    turns = np.load(out)
    inside = (turns["end"] >= w0) & (turns["end"] <= w1)
    return FloorRun((cpu1 - cpu0) / max(1e-9, w1 - w0), float(inside.sum()) / (w1 - w0),
                    _pct(turns["frames"][inside].astype(float), 50), int(turns["puts"]),
                    got[0] / max(1, n_sent) if publish is not None else float("nan"))


@dataclass(frozen=True)
class IntakeCost:
    turn_s: float  # the reads come this far apart
    public_us: float  # CPU µs a frame through python-can's recv
    gateway_us: float  # through the gateway's intake


def intake_cost(*, bus: Transport, load: Load, seconds: float, tmp: Path,
                pin_core: int | None, turn_s: float = 0.002) -> IntakeCost:
    """CPU µs a frame, taking every readable frame once every ``turn_s`` (as the busy
    loop does): python-can's public ``recv`` (until it returns nothing) against the
    gateway's intake, the same paced frames."""

    def reader(kind: Any) -> Callable[[Any], Callable[[], int]]:
        def read(rx: Any) -> Callable[[], int]:
            drain = open_intake(rx, kind=kind).drain_raw

            def turn() -> int:
                time.sleep(turn_s)  # a busy turn's gathering (pacing, not an event)
                return len(drain(timeout=0.1))

            return turn

        return read

    out = []
    for interface, kind in ((bus.public, "recv"), (bus.interface, "auto")):
        cpu, _, frames, wall = _paced_reader(bus, load, seconds, tmp, pin_core, interface,
                                             reader(kind))
        out.append(cpu * wall / max(1, frames) * 1e6)
    return IntakeCost(turn_s, out[0], out[1])


def remote_transport(port: int) -> Transport:
    channel = f"ws://127.0.0.1:{port}/"
    return Transport("remote", channel, "remote", "remote")


def socketcan_transport(channel: str) -> Transport:
    return Transport("seaskin_socketcan", channel, "socketcan", "socketcan")


def run_live(model: Path, *, loads: tuple[Load, ...], seconds: float, budget_ms: float,
             channel: str | None = None, say: Any = print, pin_core: int | None = None,
             intake_load: Load | None = None, pub_floor: bool = True,
             ) -> tuple[Transport, IntakeCost | None, list[LoadFigures]]:
    """Every load through the gateway and its floor. ``channel``: a SocketCAN interface
    (``can0``, ``vcan0``); without it, a python-can-remote server on a virtual bus is
    spawned (the dev extra). ``intake_load``: measure :func:`intake_cost` at that load.
    ``pub_floor``: also the publication floor at every load."""
    gateway = str(Path(sys.executable).parent / "seaskin-gateway")
    with tempfile.TemporaryDirectory(prefix="seaskin-bench-") as d:
        tmp = Path(d)
        can_port, z_port, mav_port = free_ports(3)
        router = f"tcp/127.0.0.1:{z_port}"
        procs: list[subprocess.Popen[Any]] = []
        try:
            if channel is None:
                bus = remote_transport(can_port)
                srv = subprocess.Popen([sys.executable, "-m", "can_remote", "-i", "virtual",
                                        "-c", f"bench{can_port}", "-H", "127.0.0.1", "-p",
                                        str(can_port)], stdout=subprocess.DEVNULL,
                                       stderr=subprocess.DEVNULL)
                procs.append(srv)
                _wait_port(can_port, srv)
            else:
                bus = socketcan_transport(channel)
            cost = None
            if intake_load is not None:
                say(f"live: intake cost, {intake_load}, {bus.public} recv and the gateway's")
                cost = intake_cost(bus=bus, load=intake_load, seconds=seconds, tmp=tmp,
                                   pin_core=pin_core)
            rtr = subprocess.Popen([gateway, "router", "--listen", router],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            procs.append(rtr)
            _wait_port(z_port, rtr)
            figures = []
            for load in loads:
                say(f"live: {load} through the gateway, then its floor"
                    + (" and its publication floor" if pub_floor else ""))
                g = gateway_run(gateway=gateway, tmp=tmp, bus=bus, router=router, load=load,
                                model=model, mav_port=mav_port, budget_ms=budget_ms,
                                seconds=seconds, pin_core=pin_core)
                hint = g.cost_p50_ms / 1000 if np.isfinite(g.cost_p50_ms) else 0.0
                f = floor_run(bus=bus, load=load, model=model, seconds=seconds, tmp=tmp,
                              pin_core=pin_core, budget_ms=budget_ms, cost_hint_s=hint,
                              busy_hint=bool(g.busy >= 0.5))
                pf = None
                if pub_floor:
                    cfg = _gateway_config(tmp, bus, router, load, model, mav_port, budget_ms)
                    pf = floor_run(bus=bus, load=load, model=model, seconds=seconds, tmp=tmp,
                                   pin_core=pin_core, budget_ms=budget_ms, cost_hint_s=hint,
                                   busy_hint=bool(g.busy >= 0.5), publish=(cfg, router))
                figures.append(LoadFigures(load, g, f, pf))
        finally:
            for p in reversed(procs):
                _stop(p)
    return bus, cost, figures
