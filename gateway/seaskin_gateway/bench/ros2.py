"""What the ROS 2 publisher adds: CPU of a live turn (``Pipeline.process`` and the sinks'
``on_wrenches``) with [ros2] off and on, in the same run.

3 fingers × 1 sample a turn (a turn per sample at 3 × 500 Hz), the model, the Zenoh sink
(JSON wrench and taxels) as a client of a router in its own process and a subscriber of
every key in a third process (so every put is routed and sent), with and without the
ROS 2 sink on the same session (rmw_zenoh mode: WrenchStamped + attachment per sample).
CPU is this process's, all threads (Zenoh's included); the two are interleaved round by
round, each figure the best of ``rounds``.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..ports import free_ports

_SUBSCRIBER = """
import json, sys, threading, zenoh
c = zenoh.Config()
c.insert_json5("mode", '"client"'); c.insert_json5("connect/endpoints", json.dumps([sys.argv[1]]))
c.insert_json5("scouting/multicast/enabled", "false")
s = zenoh.open(c); n = [0]
sub = s.declare_subscriber("**", lambda x: n.__setitem__(0, n[0] + 1))
print("subscriber: ready", flush=True); sys.stdin.read(); print(n[0], flush=True)
"""


@dataclass(frozen=True)
class Ros2Cost:
    off_us: float  # CPU a turn, [ros2] off
    on_us: float  # … on
    samples: int  # a turn

    @property
    def added(self) -> float:
        return self.on_us / self.off_us - 1.0


def ros2_cost(model: Path, *, turns: int = 1500, rounds: int = 3, fingers: int = 3,
              say: Any = print) -> Ros2Cost:
    from ..config_files import load_gateway_config, load_skin
    from ..core.gateway_config import FingerConfig
    from ..core.pipeline import FingerModel, Pipeline
    from ..onnx_session import open_estimator
    from ..sinks.ros2_sink import Ros2Sink
    from ..sinks.zenoh_sink import ZenohSink
    from .live import _stop, _wait_line, _wait_port
    from .turn import RATE_HZ, _turn

    (port,) = free_ports(1)
    router = f"tcp/127.0.0.1:{port}"
    gateway = str(Path(sys.executable).parent / "seaskin-gateway")
    skin = load_skin()
    base = load_gateway_config()
    cfg = dataclasses.replace(
        base, vehicle="benchros", fingers=tuple(FingerConfig(f"f{k}", k, skin)
                                               for k in range(fingers)),
        zenoh=dataclasses.replace(base.zenoh, mode="client", connect=(router,)),
        ros2=dataclasses.replace(base.ros2, enabled=True))
    est = open_estimator(model, [skin], threads=1, batch=base.model.batch, verify=False)
    procs: list[subprocess.Popen[Any]] = []
    try:
        rtr = subprocess.Popen([gateway, "router", "--listen", router],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        procs.append(rtr)
        _wait_port(port, rtr)
        sub = subprocess.Popen([sys.executable, "-c", _SUBSCRIBER, router],
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        procs.append(sub)
        _wait_line(sub, "subscriber: ready", 60)
        zs = ZenohSink(cfg, lambda req: {})
        ros = Ros2Sink(cfg, zs.session)
        rng = np.random.default_rng(0)
        pipe = Pipeline(cfg, {f.name: FingerModel(est.run) for f in cfg.fingers})
        t = 0.0
        while any(f.baseline.state != "settled" for f in pipe.fingers) or t < 1.0:
            pipe.process(_turn(fingers, 1, t, rng))  # type: ignore[arg-type]
            t += 1 / RATE_HZ
        time.sleep(0.5)  # the subscriber's routes (declarations cross two processes)
        best = {False: np.inf, True: np.inf}
        for _ in range(rounds):
            for on in (False, True):
                sinks = [zs, ros] if on else [zs]
                batches = []
                for _ in range(turns):
                    batches.append(_turn(fingers, 1, t, rng))
                    t += 1 / RATE_HZ
                c0 = time.process_time_ns()
                for b in batches:
                    out = pipe.process(b)  # type: ignore[arg-type]
                    for s in sinks:
                        s.on_wrenches(out)
                time.sleep(0.05)  # Zenoh's threads send what was put (their CPU counts)
                cpu = (time.process_time_ns() - c0) / turns / 1e3
                best[on] = min(best[on], cpu)
        ros.close()
        zs.close()
        assert sub.stdin is not None
        sub.stdin.close()
    finally:
        for p in reversed(procs):
            _stop(p)
    return Ros2Cost(float(best[False]), float(best[True]), fingers)
