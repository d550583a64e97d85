"""``seaskin-host demo``: the whole chain on one machine, no hardware.

    Zenoh router ─┬─ gateway (client) ─── python-can remote server ─── simulator (dive)
                  └─ dashboard (client)        gateway ── MAVLink ──> udp 127.0.0.1:14550

Each part is its own process in its own process group (see :mod:`.supervisor`),
started in dependency order and awaited on what it prints (the gateway also on its
first health message over Zenoh); the simulator starts last, once the dashboard is up,
so that a page opened at once sees the dive from its start. The demo prints the
dashboard's URL, runs until Ctrl-C, SIGTERM or ``--duration``, and stops every group
it started.
"""

from __future__ import annotations

import logging
import shutil
import signal
import socket
import sys
import tempfile
import threading
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

from seaskin_gateway.core.errors import ConfigError, SeaskinError
from seaskin_gateway.core.schema import ROOT
from seaskin_gateway.zenoh_conf import client_settings

from . import toml_out
from .supervisor import Child, ChildFailed, ChildSpec, Supervisor

log = logging.getLogger(__name__)

GATEWAY_READY_S = 60.0  # model load and Zenoh connect on a busy 2-core machine


@dataclass(frozen=True)
class DemoOptions:
    duration_s: float = 0.0  # 0: until signalled
    dashboard_port: int | None = None  # None: 8080 if free, else any; 0: any
    router_port: int | None = None  # None: 7447 if free, else any; 0: any
    can_port: int = 0  # 0: any free port
    mavlink: str = "udpout:127.0.0.1:14550"
    scenario: str = "dive"
    depth_m: float = 30.0  # the dive's depth: first grasp after 5 s + descent + 10 s
    descent_m_s: float = 1.0
    fingers: int = 3
    faults: tuple[str, ...] = ()
    config: Path | None = None  # the gateway config to start from (default: the demo's)
    model: Path | None = None
    workdir: Path | None = None
    extra_sim_args: tuple[str, ...] = field(default_factory=tuple)
    servo_channel: int = 9  # grip: the simulated gripper's servo (the assist drives it)
    foxglove_port: int | None = None  # None: 8765 if free, else any; 0: any; -1: none


class _Interrupted(Exception):
    """A signal asked the demo to stop."""


DEFAULT_DASHBOARD_PORT = 8080
DEFAULT_ROUTER_PORT = 7447
DEFAULT_FOXGLOVE_PORT = 8765  # Foxglove's default


def free_port(preferred: int = 0) -> int:
    """``preferred`` if nothing listens on it (0: any free port). Tested as a server
    binds (SO_REUSEADDR, as the Zenoh router and aiohttp do): connections of a run that
    just ended, in TIME-WAIT for a minute, do not make the port look taken."""
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", preferred))
        except OSError:
            s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def choose_port(asked: int | None, default: int, what: str) -> int:
    """The port asked for (0: any); not asked: ``default``, or any if it is taken."""
    if asked is not None:
        return asked or free_port()
    port = free_port(default)
    if port != default:
        say(f"port {default} is taken: {what} on {port}")
    return port


def tool(name: str) -> str:
    """A console script of this install (beside this interpreter), else from PATH."""
    here = Path(sys.executable).parent / name
    if here.exists():
        return str(here)
    found = shutil.which(name)
    if found is None:
        raise SeaskinError(f"{name} is not installed (pip install -e '.[host]')")
    return found


def _resolve(base: Path, value: Any) -> Any:
    if isinstance(value, str) and value and not Path(value).is_absolute():
        return str((base / value).resolve())
    return value


def gateway_config(source: Path, *, can_channel: str, router: str, mavlink: str,
                   model: Path | None, workdir: Path) -> tuple[dict[str, Any], str]:
    """The demo config with this run's endpoints; relative paths made absolute."""
    try:
        data = tomllib.loads(source.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(source, None, f"cannot read the gateway config: {exc}") from None
    base = source.parent
    data.setdefault("bus", {})["channel"] = can_channel
    data["bus"]["interface"] = "remote"
    zen = data.setdefault("zenoh", {})
    zen.update(mode="client", connect=[router])
    if "config_file" in zen:
        zen["config_file"] = _resolve(base, zen["config_file"])
    data.setdefault("mavlink", {})["url"] = mavlink
    m = data.setdefault("model", {})
    if model is not None:  # one model for every finger, instead of the config's
        m["path"] = str(model.resolve())
        m.pop("folder", None)
        m.pop("generic", None)
    for key in ("path", "folder", "generic"):
        if key in m:
            m[key] = _resolve(base, m[key])
    for finger in data.get("finger", []):
        if "skin" in finger:
            finger["skin"] = _resolve(base, finger["skin"])
    dl = data.get("divelog")
    if isinstance(dl, dict):
        dl["folder"] = str(workdir / "divelogs")
    vehicle = str(data.get("gateway", {}).get("vehicle", "rov1"))
    return data, vehicle


class _Probe:
    """A Zenoh client of the demo's router that notices the gateway's first messages."""

    def __init__(self, router: str, vehicle: str) -> None:
        self.session = client_settings([router]).open()
        self.health = threading.Event()
        self.wrench = threading.Event()

        def on_sample(sample: Any) -> None:
            key = str(sample.key_expr)
            if key.endswith("/gateway/health"):
                self.health.set()
            elif key.endswith("/wrench"):
                self.wrench.set()

        self.sub = self.session.declare_subscriber(f"{ROOT}/{vehicle}/**", on_sample)

    def close(self) -> None:
        self.sub.undeclare()
        self.session.close()


def _await(event: threading.Event, child: Child, what: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not event.wait(0.1):  # also watch the child: it may die instead
        if not child.alive:
            raise ChildFailed(f"{child.spec.name} exited with code {child.popen.returncode} "
                              f"before {what}; its log: {child.log_path}\n"
                              + child.last_lines())
        if time.monotonic() > deadline:
            raise ChildFailed(f"no {what} within {timeout_s:g} s; {child.spec.name}'s log: "
                              f"{child.log_path}\n" + child.last_lines())


def say(text: str) -> None:
    print(f"demo: {text}", flush=True)


def plain_router_notice(router: str) -> list[str]:
    """What the demo's plain router allows, and where the secured setup is."""
    return [f"the router on {router} is plain TCP without access control: anything that "
            "reaches it can publish a wrench, an overload or a whole fake vehicle, and the "
            "dashboard shows it (it refuses only what breaks the payload schemas)",
            "for a vehicle, use the secured setup: mutual TLS and the router's ACL "
            "(`seaskin-gateway keys generate`, docs/reliability.md, 'Security setup')"]


def _start_foxglove(sup: Supervisor, router: str, asked: int | None) -> list[str]:
    """``seaskin-host foxglove`` on 8765 (Foxglove's default; any free port if taken);
    the lines that say where (the WebSocket URL and the app's link)."""
    if asked == -1:
        return []
    port = choose_port(asked, DEFAULT_FOXGLOVE_PORT, "Foxglove server")
    fox = sup.start(ChildSpec("foxglove", (tool("seaskin-host"), "foxglove", "--connect",
                                           router, "--port", str(port)),
                              r"foxglove: (ws://\S+)"))
    assert fox.match is not None
    from ..foxglove.live import app_url

    ws = fox.match.group(1)
    say(f"foxglove server up at {ws}")
    return [f"foxglove {ws} (layout: deploy/foxglove/seaskin-layout.json)",
            f"foxglove app {app_url(ws)}"]


def run_demo(opts: DemoOptions) -> int:
    from seaskin_gateway.config_files import demo_config_path

    workdir = opts.workdir or Path(tempfile.mkdtemp(prefix="seaskin-demo-"))
    workdir.mkdir(parents=True, exist_ok=True)
    sup = Supervisor(workdir)
    router = f"tcp/127.0.0.1:{choose_port(opts.router_port, DEFAULT_ROUTER_PORT, 'router')}"
    dashboard_port = choose_port(opts.dashboard_port, DEFAULT_DASHBOARD_PORT, "dashboard")
    can_port = opts.can_port or free_port()
    can_channel = f"ws://127.0.0.1:{can_port}/"
    config, vehicle = gateway_config(opts.config or demo_config_path(),
                                     can_channel=can_channel, router=router,
                                     mavlink=opts.mavlink, model=opts.model, workdir=workdir)
    relay = None
    gripper_port = 0
    if opts.scenario == "grip":  # the gripper answers the servo: the assist closes the loop
        from .mavrelay import MavRelay, udp_address

        gripper_port = free_udp_port()
        relay = MavRelay(gripper_port, udp_address(opts.mavlink))
        config.setdefault("mavlink", {})["url"] = f"udpout:127.0.0.1:{relay.port}"
        config.setdefault("grip", {}).update(assist="servo", servo_channel=opts.servo_channel)
    config_path = workdir / "gateway.toml"
    config_path.write_text(toml_out.dumps(config), encoding="utf-8")

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        raise _Interrupted(signal.Signals(signum).name)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    probe: _Probe | None = None
    failed: str | None = None
    try:
        say(f"logs and config in {workdir}")
        sup.start(ChildSpec("router", (tool("seaskin-gateway"), "router", "--listen", router),
                            r"zenoh router listening"))
        say(f"zenoh router on {router}")
        for line in plain_router_notice(router):
            say(line)
        sup.start(ChildSpec("can", (sys.executable, "-m", "can_remote", "-i", "virtual",
                                    "-c", f"seaskin-demo-{can_port}", "-H", "127.0.0.1",
                                    "-p", str(can_port)), r"Server listening"))
        say(f"python-can remote server on {can_channel}")
        probe = _Probe(router, vehicle)
        gateway = sup.start(ChildSpec("gateway", (tool("seaskin-gateway"), "run", "--config",
                                                  str(config_path)),
                                        r"seaskin-gateway: running"))
        _await(probe.health, gateway, "gateway health on Zenoh", GATEWAY_READY_S)
        say(f"gateway {vehicle!r} up (pid {gateway.popen.pid}); MAVLink to {opts.mavlink}")
        ros2 = config.get("ros2", {})
        if ros2.get("enabled"):
            from seaskin_gateway.ros2.topics import summary

            say(summary(vehicle, [str(f["name"]) for f in config.get("finger", [])],
                        mode=ros2.get("mode", "rmw_zenoh"), domain_id=ros2.get("domain_id", 0),
                        router=router))
        monitor = sup.start(ChildSpec("monitor", (
            tool("seaskin-host"), "monitor", "--mode", "client", "--connect", router,
            "--port", str(dashboard_port)), r"dashboard: (http://\S+)"))
        assert monitor.match is not None
        url = monitor.match.group(1)
        say(f"dashboard up at {url}")
        foxglove = _start_foxglove(sup, router, opts.foxglove_port)
        sim_argv = [tool("seaskin-sim"), "stream", "--scenario", opts.scenario,
                    "--interface", "remote", "--channel", can_channel,
                    "--fingers", str(opts.fingers)]
        if opts.scenario == "dive":
            sim_argv += ["--depth-m", f"{opts.depth_m:g}",
                         "--descent-m-s", f"{opts.descent_m_s:g}"]
        if relay is not None:
            sim_argv += ["--gripper-mavlink", f"udpin:127.0.0.1:{gripper_port}",
                         "--servo-channel", str(opts.servo_channel)]
            say(f"simulated gripper on MAVLink (servo {opts.servo_channel}); the gateway's "
                f"grip assist drives it, {opts.mavlink} sees both")
        for fault in opts.faults:
            sim_argv += ["--fault", fault]
        sim = sup.start(ChildSpec("sim", (*sim_argv, *opts.extra_sim_args), r"streaming"))
        say(f"simulator streaming scenario {opts.scenario!r} with {opts.fingers} fingers "
            f"(pid {sim.popen.pid})")
        _await(probe.wrench, gateway, "wrench on Zenoh", GATEWAY_READY_S)
        say(f"process groups {' '.join(str(p) for p in sup.pgids())}")
        say(f"dashboard {url}")
        for line in foxglove:
            say(line)
        say(f"terminal view: seaskin-host watch --connect {router}")
        say("running " + (f"for {opts.duration_s:g} s" if opts.duration_s > 0
                          else "until Ctrl-C"))
        end = time.monotonic() + opts.duration_s if opts.duration_s > 0 else None
        while end is None or time.monotonic() < end:
            dead = sup.first_dead()
            if dead is not None and dead.spec.name == "sim" and dead.popen.returncode == 0:
                say(f"simulator finished scenario {opts.scenario!r}: starting it again")
                sup.restart(dead)
                say(f"process groups {' '.join(str(p) for p in sup.pgids())}")
                continue
            if dead is not None:
                failed = (f"{dead.spec.name} exited with code {dead.popen.returncode}; "
                          f"its log: {dead.log_path}\n{dead.last_lines()}")
                break
            time.sleep(0.2)  # supervising: children have no single event to wait on
    except _Interrupted as exc:
        say(f"{exc}: stopping")
    except ChildFailed as exc:
        failed = str(exc)
    finally:
        for s in previous:
            signal.signal(s, signal.SIG_IGN)  # a second Ctrl-C must not abort the cleanup
        if probe is not None:
            probe.close()
        codes = sup.stop_all()
        if relay is not None:
            relay.close()
        for s, handler in previous.items():
            signal.signal(s, handler)
    say("stopped " + ", ".join(f"{k} ({v})" for k, v in codes.items()))
    if failed:
        print(f"seaskin-host demo: error: {failed}", file=sys.stderr)
        return 1
    return 0
