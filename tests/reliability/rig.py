"""Real processes for the reliability suites: a gateway config, the gateway, the simulator.

Everything starts as its own process, reached over loopback (or a netns veth), and is
waited on by the lines it prints, never by fixed sleeps.
"""

from __future__ import annotations

import os
import queue
import subprocess
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

from gateway_tests.gwkit import tiny_model
from support import script, stop_process


def model(folder: Path) -> Path:
    """A small real ONNX model with its card (the gateway tests' linear 'CNN')."""
    return tiny_model(folder)


def write_config(path: Path, *, channel: str, model_dir: Path, fingers: int = 2,
                 zenoh: Sequence[str] | None = None, zenoh_file: Path | None = None,
                 mavlink: str | None = None, divelog: Path | None = None,
                 flush_s: float = 0.5, extra: str = "") -> Path:
    lines = ["[gateway]", 'vehicle = "rov1"', "", "[bus]", 'interface = "remote"',
             f'channel = "{channel}"', ""]
    for n in range(fingers):
        lines += ["[[finger]]", f'name = "f{n}"', f"node = {n}", ""]
    lines += ["[model]", f'path = "{model_dir}"', ""]
    if zenoh is None:
        lines += ["[zenoh]", "enabled = false", ""]
    else:
        lines += ["[zenoh]", 'mode = "client"',
                  "connect = [" + ", ".join(f'"{e}"' for e in zenoh) + "]"]
        if zenoh_file is not None:
            lines.append(f'config_file = "{zenoh_file}"')
        lines += ["health_period_s = 0.5", ""]
    if mavlink is None:
        lines += ["[mavlink]", "enabled = false", ""]
    else:
        lines += ["[mavlink]", f'url = "{mavlink}"', "rate_hz = 10.0", ""]
    if divelog is not None:
        lines += ["[divelog]", "enabled = true", f'folder = "{divelog}"',
                  f"flush_s = {flush_s}", ""]
    path.write_text("\n".join(lines) + extra)
    return path


class Proc:
    """A child process whose stdout and stderr lines are collected by threads."""

    def __init__(self, args: Sequence[str], *, prefix: Sequence[str] = (),
                 env: Mapping[str, str] | None = None) -> None:
        self.args = list(args)
        self.popen = subprocess.Popen([*prefix, *args], stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True, bufsize=1,
                                      env=None if env is None else {**os.environ, **env})
        self.out: list[str] = []
        self.err: list[str] = []
        self._lines: queue.Queue[str] = queue.Queue()
        for stream, sink, q in ((self.popen.stdout, self.out, self._lines),
                                (self.popen.stderr, self.err, self._lines)):
            threading.Thread(target=self._pump, args=(stream, sink, q), daemon=True).start()

    @staticmethod
    def _pump(stream: IO[str] | None, sink: list[str], q: queue.Queue[str] | None) -> None:
        assert stream is not None
        for line in stream:
            sink.append(line)
            if q is not None:
                q.put(line)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def wait_line(self, text: str, timeout: float = 60.0) -> str:
        """The first line (stdout or stderr) containing ``text``."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                line = self._lines.get(timeout=0.1)
            except queue.Empty:
                if self.popen.poll() is not None and self._lines.empty():
                    break
                continue
            if text in line:
                return line
        raise AssertionError(f"{self.args[0]} never printed {text!r}; rc "
                             f"{self.popen.poll()}; stderr: {''.join(self.err)[-2000:]}")

    def stop(self, timeout: float = 15.0) -> int:
        stop_process(self.popen, timeout)  # type: ignore[arg-type]
        return int(self.popen.returncode)


def gateway(config: Path, *extra: str, prefix: Sequence[str] = (),
            env: Mapping[str, str] | None = None) -> Proc:
    p = Proc([script("seaskin-gateway"), "run", "--config", str(config), *extra],
             prefix=prefix, env=env)
    p.wait_line("seaskin-gateway: running")
    return p


def sim(channel: str, *extra: str, fingers: int = 2, prefix: Sequence[str] = ()) -> Proc:
    p = Proc([script("seaskin-sim"), "stream", "--interface", "remote", "--channel", channel,
              "--fingers", str(fingers), *extra], prefix=prefix)
    p.wait_line("seaskin-sim: streaming")
    return p


def zenoh_session(config: Path | Mapping[str, Any] | str) -> Any:
    """A real Zenoh session: from a JSON5 file, from ``{json5 path: value}``, or a client
    of the router at an endpoint (multicast scouting off in every case)."""
    import json

    import zenoh

    if isinstance(config, Path):
        return zenoh.open(zenoh.Config.from_file(str(config)))
    if isinstance(config, str):
        config = {"mode": "client", "connect/endpoints": [config]}
    conf = zenoh.Config()
    for k, v in {"scouting/multicast/enabled": False, **config}.items():
        conf.insert_json5(k, json.dumps(v))
    return zenoh.open(conf)


def wait_for(cond: Callable[[], object], timeout: float, what: str,
             every: float = 0.05) -> None:
    """Poll ``cond`` until it is truthy (bounded by ``timeout``)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(every)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")
