"""Benchmark: does ``seaskin-host foxglove`` keep up with 3 fingers × 500 Hz, and at what CPU?

Starts a real Zenoh router and a real ``seaskin-host foxglove`` (each its own process), a
publisher process pushing wrench + taxels + grip for ``--fingers`` fingers at ``--rate``
Hz each (in bursts every 10 ms, as the gateway publishes a turn), with status, depth,
health and a log line, and a Foxglove WebSocket client here (aiohttp) subscribed to every
channel. Over ``--seconds`` (after a warm-up) it prints the server's process CPU time per
wall second (``/proc/PID/stat`` utime + stime), what was published and what the client
received per second. A figure, not a test: ``make bench-foxglove``.

The floor, in the same run (``--check both``, the default, runs all four): the same
load through a **bare** server process — a Zenoh subscriber and foxglove-sdk's server,
each sample's bytes logged on its key's channel, nothing parsed or checked — once
taking the FIFO a sample at a time (``recv()``, the plain loop, Zenoh's defaults) and
once as the live server does (``ZenohFeed``'s batches, one Zenoh receive thread). Each
mode's CPU is also given as a multiple of the plain floor's: a ratio holds better than
a percentage on a machine others load.

    python -m seaskin_host.foxglove.bench [--fingers 3] [--rate 500] [--seconds 20]
        [--check all|slow|bare|bare-batched|both]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import re
import struct
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

PROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
HIGH_RATE = ("wrench", "taxels", "grip")
MODES = ("all", "slow", "bare", "bare-batched")  # the server's --check, then the floors


def _bin(name: str) -> str:
    path = Path(sys.executable).parent / name
    return str(path) if path.exists() else name


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _part(thread_name: str) -> str:
    """Whose a thread of the server is, by its name: Zenoh's runtime (rx-N, tx-N,
    app-N, net-N, acc-N), foxglove-sdk's (tokio-rt-worker: the WebSocket sender), else
    Python's (the drain, the arrows' ticker, the main thread)."""
    if thread_name.startswith("tokio-rt"):
        return "sdk"
    if re.fullmatch(r"(rx|tx|app|net|acc)-\d+", thread_name):
        return "zenoh"
    return "python"


def _cpu_parts(pid: int) -> dict[str, float]:
    """Seconds of CPU per part of the process (its threads' utime + stime)."""
    out: dict[str, float] = {}
    tck = os.sysconf("SC_CLK_TCK")
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            text = (task / "stat").read_text()
        except OSError:  # a thread that ended
            continue
        name = text[text.index("(") + 1:text.rindex(")")]
        fields = text.rsplit(")", 1)[1].split()
        part = _part(name)
        out[part] = out.get(part, 0.0) + (int(fields[11]) + int(fields[12])) / tck
    return out


class _Child:
    def __init__(self, cmd: list[str]) -> None:
        self.p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                  text=True, bufsize=1)
        self.lines: list[str] = []

    def wait_for(self, pattern: str, timeout: float = 30.0) -> re.Match[str]:
        rx = re.compile(pattern)
        found: list[re.Match[str]] = []
        done = threading.Event()

        def read() -> None:
            assert self.p.stdout is not None
            for line in self.p.stdout:
                self.lines.append(line.rstrip())
                m = rx.search(line)
                if m and not found:
                    found.append(m)
                    done.set()
            done.set()

        threading.Thread(target=read, daemon=True).start()
        if not done.wait(timeout) or not found:
            raise RuntimeError(f"{self.p.args!r}: no {pattern!r}:\n"
                               + "\n".join(self.lines[-20:]))
        return found[0]

    def stop(self) -> None:
        if self.p.poll() is None:
            self.p.terminate()
            try:
                self.p.wait(10)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait(5)


# -- the publisher (its own process) -------------------------------------------------------
def publish(endpoint: str, fingers: int, rate: float, seconds: float) -> None:
    from seaskin_gateway.config_files import load_skin
    from seaskin_gateway.core import schema
    from seaskin_gateway.zenoh_conf import client_settings

    vehicle = "rov1"
    names = [f"f{i}" for i in range(fingers)]
    taxel_names = list(load_skin().taxel_names)
    session = client_settings([endpoint]).open()
    pubs = {(f, k): session.declare_publisher(schema.key_finger(vehicle, f, k))
            for f in names for k in (*HIGH_RATE, "status")}
    slow = {k: session.declare_publisher(k) for k in (
        schema.key_depth(vehicle), schema.key_health(vehicle), schema.key_log(vehicle))}
    burst_s = 0.01
    per_burst = max(1, round(rate * burst_s))
    seq = 0
    sent = 0
    start = time.monotonic()
    next_at = start
    next_slow = start
    print("publisher: running", flush=True)
    while time.monotonic() - start < seconds:
        now_wall = time.time()
        for i in range(per_burst):
            seq += 1
            t = now_wall - (per_burst - 1 - i) / rate
            for node, f in enumerate(names):
                fz = 5.0 + 3.0 * ((seq % 500) / 500)
                pubs[f, "wrench"].put(schema.dumps(schema.wrench_payload(
                    vehicle=vehicle, finger=f, node=node, seq=seq & 0xFF, t=t, t_pub=now_wall,
                    raw=(0.1, -0.2, fz, 0.01), filtered=(0.1, -0.2, fz, 0.01),
                    flags=["contact"], contact=True)))
                pubs[f, "taxels"].put(schema.dumps(schema.taxels_payload(
                    vehicle=vehicle, finger=f, node=node, seq=seq & 0xFF, t=t,
                    names=taxel_names, taxel_v=[0.01 * k for k in range(len(taxel_names))],
                    saturated=[False] * len(taxel_names))))
                pubs[f, "grip"].put(schema.dumps(schema.grip_payload(
                    vehicle=vehicle, finger=f, node=node, seq=seq & 0xFF, t=t,
                    state="holding", margin=0.5, confidence=0.9, slip="none", mu=0.5)))
                sent += 3
        if time.monotonic() >= next_slow:
            next_slow += 1.0
            for node, f in enumerate(names):
                pubs[f, "status"].put(schema.dumps(schema.status_payload(
                    vehicle=vehicle, finger=f, node=node, contact=True, baseline="settled",
                    flags=["contact"], skin=None, rate_hz=rate)))
            slow[schema.key_depth(vehicle)].put(schema.dumps(schema.depth_payload(
                vehicle=vehicle, t=now_wall, pressure_pa=3e5, depth_m=20.0, temperature_c=10.0,
                sensor_fault=False)))
            slow[schema.key_health(vehicle)].put(schema.dumps(schema.health_payload(
                vehicle=vehicle, uptime_s=time.monotonic() - start, counters={"samples": seq},
                rates_hz={}, latency_ms={}, model={"name": "bench"})))
            slow[schema.key_log(vehicle)].put(schema.dumps(schema.log_payload(
                t=now_wall, level=30, message="bench", name="bench")))
        next_at += burst_s
        delay = next_at - time.monotonic()
        if delay > 0:
            time.sleep(delay)  # pacing the load: the rate is the point
    elapsed = time.monotonic() - start
    print(f"publisher: done {sent} high-rate messages in {elapsed:.1f} s "
          f"({sent / elapsed:.0f}/s)", flush=True)
    session.close()


# -- the floor: a bare server (its own process) ---------------------------------------------
def bare_server(endpoint: str, batched: bool) -> None:
    """Zenoh samples to foxglove-sdk's server with nothing in between: each key's channel
    (as the live server's), the payload bytes logged as they came, stamped on arrival."""
    import signal

    import foxglove
    import zenoh
    from seaskin_gateway.core import channels, schema
    from seaskin_gateway.zenoh_conf import client_settings

    from .live import FIFO_SAMPLES, ZenohFeed, one_rx_thread

    if batched:  # the live server's runtimes too (the SDK's is made with the server)
        one_rx_thread()
    ctx = foxglove.Context()
    server = foxglove.start_server(name="bare", host="127.0.0.1", port=0, context=ctx)
    chans: dict[str, Any] = {}

    def channel(key: str) -> Any:
        ch = chans.get(key)
        if ch is None:
            spec = channels.channel_for_key(key)
            assert spec is not None, key
            ch = chans[key] = foxglove.Channel(spec.topic, message_encoding="json",
                                               schema=foxglove.Schema(
                                                   name=spec.schema_name,
                                                   encoding=spec.schema_encoding,
                                                   data=spec.schema_data),
                                               context=ctx).base
        return ch

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    settings = client_settings([endpoint])
    print(f"foxglove: ws://127.0.0.1:{server.port}", flush=True)
    if batched:  # as the live server: all but the checks

        def many(batch: list[tuple[str, bytes]]) -> None:
            now = time.time_ns()
            for key, data in batch:
                ch = channel(key)
                if ch.has_sinks():
                    ch.log(data, now, None)

        feed = ZenohFeed(settings, many).start()
        stop.wait()
        feed.close()
    else:
        session = settings.open()
        sub = session.declare_subscriber(schema.all_vehicles(),
                                         zenoh.handlers.FifoChannel(FIFO_SAMPLES))

        def drain() -> None:
            while True:
                try:
                    sample = sub.recv()
                except Exception:
                    return
                ch = channel(str(sample.key_expr))
                if ch.has_sinks():
                    ch.log(sample.payload.to_bytes(), time.time_ns(), None)

        threading.Thread(target=drain, daemon=True).start()
        stop.wait()
        session.close()
    server.stop()


# -- the client (here) ---------------------------------------------------------------------
class _Client:
    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()
        self.topic_of: dict[int, str] = {}
        self.stop = threading.Event()
        self.ready = threading.Event()

    async def run(self, url: str) -> None:
        import aiohttp

        subs: dict[int, str] = {}
        async with aiohttp.ClientSession() as http, http.ws_connect(
                url, protocols=PROTOCOLS, max_msg_size=0) as ws:
            while not self.stop.is_set():
                try:
                    msg = await ws.receive(timeout=0.5)
                except TimeoutError:
                    continue
                if msg.type == aiohttp.WSMsgType.TEXT:
                    op = json.loads(msg.data)
                    if op.get("op") == "advertise":
                        new = []
                        for ch in op["channels"]:
                            sid = len(subs) + 1
                            subs[sid] = ch["topic"].rsplit("/", 1)[-1]
                            new.append({"id": sid, "channelId": ch["id"]})
                        await ws.send_str(json.dumps({"op": "subscribe",
                                                      "subscriptions": new}))
                        self.ready.set()
                elif msg.type == aiohttp.WSMsgType.BINARY:
                    sid = struct.unpack_from("<I", msg.data, 1)[0]
                    self.counts[subs.get(sid, "?")] += 1
                elif msg.type in (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED,
                                  aiohttp.WSMsgType.ERROR):
                    return


def bench(fingers: int, rate: float, seconds: float, warmup: float,
          check: str = "all") -> dict[str, Any]:
    from seaskin_gateway.ports import free_ports

    port = free_ports(1)[0]
    endpoint = f"tcp/127.0.0.1:{port}"
    router = _Child([_bin("seaskin-gateway"), "router", "--listen", endpoint])
    children = [router]
    try:
        router.wait_for("zenoh router listening")
        if check.startswith("bare"):
            server = _Child([sys.executable, "-m", "seaskin_host.foxglove.bench", "--bare",
                             endpoint, *(["--batched"] if check == "bare-batched" else [])])
        else:
            server = _Child([_bin("seaskin-host"), "foxglove", "--connect", endpoint,
                             "--port", "0", "--check", check])
        children.append(server)
        url = server.wait_for(r"foxglove: (ws://\S+)").group(1)
        client = _Client()
        thread = threading.Thread(target=lambda: asyncio.run(client.run(url)), daemon=True)
        thread.start()
        pub = _Child([sys.executable, "-m", "seaskin_host.foxglove.bench", "--publish",
                      endpoint, "--fingers", str(fingers), "--rate", str(rate),
                      "--seconds", str(seconds + warmup + 2)])
        children.append(pub)
        pub.wait_for("publisher: running")
        if not client.ready.wait(20):
            raise RuntimeError("no advertisement reached the client")
        time.sleep(warmup)  # let every channel be advertised and subscribed
        p0 = _cpu_parts(server.p.pid)
        c0, w0, n0 = _cpu_s(server.p.pid), time.monotonic(), Counter(client.counts)
        time.sleep(seconds)
        c1, w1, n1 = _cpu_s(server.p.pid), time.monotonic(), Counter(client.counts)
        p1 = _cpu_parts(server.p.pid)
        client.stop.set()
        pub.p.wait(seconds + warmup + 30)
        done = next((x for x in pub.lines if x.startswith("publisher: done")), "")
        wall = w1 - w0
        got = {k: (n1[k] - n0[k]) / wall for k in n1}
        high = sum(got.get(k, 0.0) for k in HIGH_RATE)
        return {"cpu_pct": 100 * (c1 - c0) / wall, "wall_s": wall,
                "parts_pct": {k: 100 * (p1[k] - p0.get(k, 0.0)) / wall for k in p1},
                "received_per_s": got, "high_rate_per_s": high,
                "target_per_s": 3 * fingers * rate, "load": os.getloadavg(),
                "publisher": done}
    finally:
        for ch in reversed(children):
            ch.stop()
        if len(children) > 1:
            children[1].p.wait(5)
            time.sleep(0.2)  # let the reader thread take the last line
            print("\n".join(x for x in children[1].lines if "stopped" in x))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fingers", type=int, default=3)
    ap.add_argument("--rate", type=float, default=500.0, help="samples/s per finger")
    ap.add_argument("--seconds", type=float, default=20.0, help="measured window")
    ap.add_argument("--warmup", type=float, default=3.0)
    ap.add_argument("--check", choices=(*MODES, "both"), default="both",
                    help="the server's --check, or a bare floor (both: one run of each)")
    ap.add_argument("--publish", metavar="ENDPOINT", help=argparse.SUPPRESS)
    ap.add_argument("--bare", metavar="ENDPOINT", help=argparse.SUPPRESS)
    ap.add_argument("--batched", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.publish:
        publish(args.publish, args.fingers, args.rate, args.seconds)
        return 0
    if args.bare:
        bare_server(args.bare, args.batched)
        return 0
    results: dict[str, dict[str, Any]] = {}
    for check in (MODES if args.check == "both" else (args.check,)):
        r = results[check] = bench(args.fingers, args.rate, args.seconds, args.warmup, check)
        got = r["received_per_s"]
        what = ("bare server (floor: no checks, " + ("batched" if check == "bare-batched"
                                                    else "a sample at a time") + ")"
                if check.startswith("bare") else f"foxglove server --check {check}")
        print(f"[bench] {what}: {args.fingers} fingers x "
              f"{args.rate:g} Hz (wrench+taxels+grip), one client subscribed to every "
              f"channel, {r['wall_s']:.1f} s, load {r['load'][0]:.1f}")
        print(f"[bench]   {r['publisher'] or 'publisher: no summary'}")
        parts = r["parts_pct"]
        print(f"[bench]   server CPU {r['cpu_pct']:.1f} % of a core (target <= 15 %): "
              + ", ".join(f"{name} {parts.get(k, 0.0):.1f}" for k, name in (
                  ("python", "Python threads"), ("zenoh", "Zenoh's runtime"),
                  ("sdk", "foxglove-sdk's sender"))))
        total = sum(got.values())
        if total > 0:  # per message: what full rate costs when the machine starves it
            per = r["cpu_pct"] / 100 / total
            full = per * (r["target_per_s"] + total - r["high_rate_per_s"])
            print(f"[bench]   {per * 1e6:.1f} us of server CPU per message received: "
                  f"{100 * full:.1f} % of a core at the full {r['target_per_s']:.0f}/s")
        print(f"[bench]   client received {r['high_rate_per_s']:.0f} high-rate messages/s "
              f"of {r['target_per_s']:.0f}/s published "
              f"({100 * r['high_rate_per_s'] / r['target_per_s']:.1f} %): "
              + ", ".join(f"{k} {got.get(k, 0):.0f}/s" for k in
                          (*HIGH_RATE, "wrench_arrows", "tf", "status", "depth", "health",
                           "log")))
    floor = results.get("bare")
    if floor and floor["cpu_pct"] > 0 and len(results) > 1:
        print("[bench] against the plain floor (bare, a sample at a time) of this run: "
              + ", ".join(f"{k} {r['cpu_pct'] / floor['cpu_pct']:.2f}x"
                          for k, r in results.items() if k != "bare")
              + "; loads " + ", ".join(f"{r['load'][0]:.1f}" for r in results.values()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
