"""Live benchmark: a saturated ``remote`` bus → the gateway process → a Zenoh subscriber.

Two runs of the same paced sender (:mod:`.pacer`, its own process; default 2 fingers ×
1 kHz = 8,000 frames/s):

1. **transport alone**: a plain python-can receiver takes the frames off the bus;
   latency = time the sample's last frame arrives − time it left the sender;
2. **gateway**: ``seaskin-gateway run`` (Zenoh client of a router in its own process,
   MAVLink on, no dive log) and a Zenoh subscriber here; latency = time the wrench
   arrives − time the sample's last frame left the sender.

Wall clocks (``time.time()``) of processes on one machine are the same clock. The
gateway's CPU share is its utime+stime over the streaming interval (``/proc``), its
memory the resident set at the end (VmRSS) and its peak (VmHWM).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config_files import load_skin
from ..core import schema
from ..core.errors import SeaskinError
from ..intake import open_intake
from ..onnx_session import open_estimator
from ..ports import free_ports
from ..zenoh_conf import client_settings


@dataclass(frozen=True)
class LiveFigures:
    frames_per_s: float
    transport_p50_ms: float
    transport_p99_ms: float
    transport_received: float  # share of samples whose last frame arrived
    transport_cpu_share: float  # a bare python-can receiver thread, same frames (whole run)
    floor_cpu_share: float  # the same plus one inference of all fingers per sample period
    gateway: GatewayRun  # the pass at the asked batch_s
    also: tuple[GatewayRun, ...] = ()  # more gateway passes, at other batch_s
    cores: int = 1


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


def _thread_cpu_s(pid: int) -> dict[str, float]:
    """CPU seconds per thread name (threads of one name summed; digits dropped)."""
    out: dict[str, float] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            comm = (task / "comm").read_text().strip()
            cpu = _stat_cpu_s(task / "stat")
        except OSError:  # the thread ended meanwhile
            continue
        name = "".join(c for c in comm if not c.isdigit()).strip("-_ ") or comm
        out[name] = out.get(name, 0.0) + cpu
    return out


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


def _pacer(channel: str, nodes: int, rate: float, seconds: float, out: Path,
           ) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "seaskin_gateway.bench.pacer", "--channel",
                             channel, "--nodes", str(nodes), "--rate", str(rate), "--seconds",
                             str(seconds), "--out", str(out)],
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


def _transport_run(channel: str, nodes: int, rate: float, seconds: float, tmp: Path,
                   pin_core: int | None, infer: Any = None) -> tuple[np.ndarray, int, float]:
    """A bare python-can receiver. With ``infer`` (a call running one inference of
    ``nodes`` images) it reads through the gateway's batch intake instead and calls
    ``infer`` whenever the last node's sample completes: the least a Python gateway on
    this bus and model must do."""
    import can

    from ..core.icd import load_icd

    icd = load_icd()
    bus = can.Bus(interface="remote", channel=channel)
    got: list[tuple[int, int, float]] = []
    stop = threading.Event()
    cpu: list[float] = []

    def rx() -> None:
        if pin_core is not None:  # where the gateway will be (0: this thread only)
            os.sched_setaffinity(0, {pin_core})
        c0, w0 = time.thread_time(), time.monotonic()
        if infer is None:  # python-can's own receive, frame by frame
            while not stop.is_set():
                m = bus.recv(0.1)
                if m is None:
                    continue
                np_ = icd.taxel.get(m.arbitration_id)
                if np_ is not None and np_[1] == 3:
                    got.append((np_[0], m.data[0], time.time()))
        else:  # the gateway's batch intake, as the gateway reads
            intake = open_intake(bus)
            while not stop.is_set():
                for m in intake.drain(timeout=0.1, max_frames=2048):
                    np_ = icd.taxel.get(m.arbitration_id)
                    if np_ is not None and np_[1] == 3:
                        got.append((np_[0], m.data[0], time.time()))
                        if np_[0] == nodes - 1:
                            infer()
            intake.close()
        cpu.append((time.thread_time() - c0) / (time.monotonic() - w0))

    th = threading.Thread(target=rx, daemon=True)
    th.start()
    out = tmp / "transport.npz"
    p = _pacer(channel, nodes, rate, seconds, out)
    try:
        _wait_line(p, "pacer: done", seconds * 3 + 60)
        p.wait(30)
        time.sleep(0.3)  # frames still in flight on loopback (no completion event exists)
    finally:
        stop.set()
        th.join(5)
        bus.shutdown()
        _stop(p)
    sends = np.load(out)
    a = np.array(got) if got else np.zeros((0, 3))
    lat = match_latency(sends, a[:, 0].astype(int), a[:, 1].astype(int), a[:, 2])
    return lat, int(sends["t_last"].shape[0]), cpu[0] if cpu else float("nan")


def _gateway_config(tmp: Path, channel: str, router: str, nodes: int, model: Path,
                    mav_port: int, batch_s: float) -> Path:
    fingers = "".join(f'[[finger]]\nname = "f{n}"\nnode = {n}\n' for n in range(nodes))
    cfg = tmp / "bench.toml"
    cfg.write_text(f'[gateway]\nvehicle = "bench"\n[bus]\ninterface = "remote"\n'
                   f'channel = "{channel}"\nbatch_s = {batch_s}\n'
                   f'{fingers}[model]\npath = "{model}"\n'
                   f'[filter]\nrate_hz = 1000.0\n[zenoh]\nmode = "client"\n'
                   f'connect = ["{router}"]\n[mavlink]\nurl = "udpout:127.0.0.1:{mav_port}"\n')
    return cfg


@dataclass(frozen=True)
class GatewayRun:
    """One pass of the paced frames through ``seaskin-gateway run`` at one ``batch_s``."""

    batch_s: float
    p50_ms: float
    p99_ms: float
    received: float  # share of samples whose wrench arrived
    cpu_share: float  # of one core
    rss_mb: float
    peak_rss_mb: float
    harness_cpu_share: float
    threads: tuple[tuple[str, float], ...]
    turns_per_s: float
    inner_p50_ms: float
    inner_p99_ms: float
    hop_p50_ms: float
    hop_p99_ms: float
    lag_p50_ms: float = float("nan")  # the newest frame's age when a turn takes it (health)
    lag_p99_ms: float = float("nan")


def _pct(x: np.ndarray, q: float) -> float:
    return float(np.percentile(x, q)) if x.size else float("nan")


def _gateway_run(*, gateway: str, tmp: Path, channel: str, router: str, nodes: int,
                 model: Path, mav_port: int, batch_s: float, rate: float, seconds: float,
                 pin_core: int | None, others: tuple[int, ...]) -> GatewayRun:
    """Start the gateway on ``channel`` (a Zenoh client of ``router``), stream, measure,
    stop it. ``others``: the harness's long-lived processes (for their CPU share)."""
    cfg = _gateway_config(tmp, channel, router, nodes, model, mav_port, batch_s)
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
        out = tmp / f"gateway-{batch_s:g}.npz"
        pacer = _pacer(channel, nodes, rate, seconds, out)
        procs.append(pacer)
        _wait_line(pacer, "pacer: streaming", 120)
        watched = (*others, pacer.pid)
        cpu0, w0 = _cpu_s(gw.pid), time.monotonic()
        th0 = _thread_cpu_s(gw.pid)
        h0 = sum(_cpu_s(pid) for pid in watched) + time.process_time()
        _wait_line(pacer, "pacer: done", seconds * 3 + 60)
        cpu1, w1 = _cpu_s(gw.pid), time.monotonic()
        th1 = _thread_cpu_s(gw.pid)
        h1 = sum(_cpu_s(pid) for pid in watched) + time.process_time()
        rss, hwm = _mem_mb(gw.pid)
        pacer.wait(30)
        sends = np.load(out)
        n_sent = int(sends["t_last"].shape[0])
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:  # let in-flight wrenches arrive
            if len(raw) >= n_sent:
                break
            time.sleep(0.05)
        sub.undeclare()
        hsub.undeclare()
        session.close()
    finally:
        for p in reversed(procs):
            _stop(p)
    parsed = [(schema.loads(b), rx) for b, rx in list(raw)]
    got = [(p["node"], p["seq"], rx) for p, rx in parsed]
    hop = np.array([rx - p["t_pub"] for p, rx in parsed]) * 1e3  # publish → here
    a = np.array(got) if got else np.zeros((0, 3))
    lat = match_latency(sends, a[:, 0].astype(int), a[:, 1].astype(int), a[:, 2])
    ok = lat[np.isfinite(lat)] * 1e3
    # health periods at full rate: turns/s, and the gateway's own bus t → publish latency
    full = [h for h in healths
            if h.get("rates_hz", {}).get("samples", 0.0) >= 0.9 * nodes * rate]
    inner = [h["latency_ms"] for h in full if h.get("latency_ms")]
    lag = [h["bus_lag_ms"] for h in full if h.get("bus_lag_ms")]
    wall = max(1e-9, w1 - w0)
    return GatewayRun(
        batch_s=batch_s, p50_ms=_pct(ok, 50), p99_ms=_pct(ok, 99),
        received=ok.size / max(1, n_sent), cpu_share=(cpu1 - cpu0) / wall, rss_mb=rss,
        peak_rss_mb=hwm, harness_cpu_share=(h1 - h0) / wall,
        threads=tuple(sorted(((k, (v - th0.get(k, 0.0)) / wall) for k, v in th1.items()),
                             key=lambda kv: -kv[1])),
        turns_per_s=_median([h["rates_hz"].get("turns", np.nan) for h in full]),
        inner_p50_ms=_median([x["p50"] for x in inner]),
        inner_p99_ms=_median([x["p99"] for x in inner]),
        hop_p50_ms=_pct(hop, 50), hop_p99_ms=_pct(hop, 99),
        lag_p50_ms=_median([x["p50"] for x in lag]), lag_p99_ms=_median([x["p99"] for x in lag]))


def run_live(model: Path, *, nodes: int = 2, rate: float = 1000.0, seconds: float = 8.0,
             say: Any = print, pin_core: int | None = None, batch_s: float = 0.0,
             also_batch_s: tuple[float, ...] = ()) -> LiveFigures:
    """With ``pin_core``, the gateway (and in the transport run, the receiver thread)
    runs on that core. The harness is left to the scheduler: confined to the other core
    of a 2-core machine it saturated it (the transport's own p99 went 5 → 16 ms).
    ``also_batch_s``: more gateway passes at those ``batch_s`` (``LiveFigures.also``)."""
    cores = len(os.sched_getaffinity(0))
    gateway = str(Path(sys.executable).parent / "seaskin-gateway")
    with tempfile.TemporaryDirectory(prefix="seaskin-bench-") as d:
        tmp = Path(d)
        can_port, z_port, mav_port = free_ports(3)
        channel = f"ws://127.0.0.1:{can_port}/"
        router = f"tcp/127.0.0.1:{z_port}"
        procs: list[subprocess.Popen[Any]] = []
        try:
            srv = subprocess.Popen([sys.executable, "-m", "can_remote", "-i", "virtual", "-c",
                                    f"bench{can_port}", "-H", "127.0.0.1", "-p",
                                    str(can_port)], stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL)
            procs.append(srv)
            _wait_port(can_port, srv)
            say(f"live: transport alone, {nodes} × {rate:g} Hz × 4 frames for {seconds:g} s")
            t_lat, n_sent, t_cpu = _transport_run(channel, nodes, rate, seconds, tmp, pin_core)
            say("live: transport + one inference per period (the floor)")
            est = open_estimator(model, [load_skin()])
            images = np.zeros((nodes, *[int(d or 1) for d in est.card.input_shape[1:]]),
                              np.float32)
            _, _, floor_cpu = _transport_run(channel, nodes, rate, seconds, tmp, pin_core,
                                             lambda: est.run(images))
            rtr = subprocess.Popen([gateway, "router", "--listen", router],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            procs.append(rtr)
            _wait_port(z_port, rtr)
            runs = []
            for b in (batch_s, *also_batch_s):
                say(f"live: through the gateway (batch {b * 1e3:g} ms)")
                runs.append(_gateway_run(gateway=gateway, tmp=tmp, channel=channel,
                                         router=router, nodes=nodes, model=model,
                                         mav_port=mav_port, batch_s=b, rate=rate,
                                         seconds=seconds, pin_core=pin_core,
                                         others=(srv.pid, rtr.pid)))
        finally:
            for p in reversed(procs):
                _stop(p)
    t_ok = t_lat[np.isfinite(t_lat)] * 1e3
    return LiveFigures(frames_per_s=nodes * rate * 4, transport_p50_ms=_pct(t_ok, 50),
                       transport_p99_ms=_pct(t_ok, 99),
                       transport_received=t_ok.size / max(1, n_sent),
                       transport_cpu_share=t_cpu, floor_cpu_share=floor_cpu,
                       gateway=runs[0], also=tuple(runs[1:]), cores=cores)
