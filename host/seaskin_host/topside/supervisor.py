"""Run a set of child processes, each in its own process group, and stop them all.

The demo's building block. Each child's output (stdout and stderr) goes to its own log
file and is scanned for a *ready* line; :meth:`Supervisor.start` returns once the line
was printed (or the child died, or the timeout passed). :meth:`Supervisor.stop_all`
sends SIGTERM to every child's process group, newest first, waits, and SIGKILLs the
group of any child still alive: nothing is left behind, grandchildren included. Where
util-linux's ``setpriv`` exists, each child also gets SIGTERM should the supervisor die
without cleaning up (SIGKILL): ``prctl(PR_SET_PDEATHSIG)``, set by ``setpriv`` before it
execs the command (the same pid; Python's ``preexec_fn`` is unsafe with threads).
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import shutil
import signal
import subprocess
import threading
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from seaskin_gateway.core.errors import SeaskinError

log = logging.getLogger(__name__)

TAIL_LINES = 30
_SETPRIV = shutil.which("setpriv")
_PARENT_DEATH = (_SETPRIV, "--pdeathsig", "TERM", "--") if _SETPRIV else ()


class ChildFailed(SeaskinError):
    """A child process exited, or never became ready."""


@dataclass(frozen=True)
class ChildSpec:
    name: str
    argv: tuple[str, ...]
    ready: str | None  # a regex: ready when an output line matches (None: once started)
    timeout_s: float = 30.0


class Child:
    """A running child: its process group, its log, and the lines it printed."""

    def __init__(self, spec: ChildSpec, log_dir: Path, env: dict[str, str],
                 append: bool = False) -> None:
        self.spec = spec
        self.log_path = log_dir / f"{spec.name}.log"
        self._log = self.log_path.open("a" if append else "w", encoding="utf-8")
        self.popen = subprocess.Popen(
            [*_PARENT_DEATH, *spec.argv], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, text=True, bufsize=1, start_new_session=True, env=env)
        self.pgid = self.popen.pid  # start_new_session: the child leads its own group
        self.tail: deque[str] = deque(maxlen=TAIL_LINES)
        self.match: re.Match[str] | None = None
        self.ready = threading.Event()
        self._rx = re.compile(spec.ready) if spec.ready is not None else None
        if self._rx is None:
            self.ready.set()
        self._reader = threading.Thread(target=self._read, name=f"read-{spec.name}",
                                        daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.popen.stdout is not None
        for line in self.popen.stdout:
            self._log.write(line)
            self._log.flush()
            line = line.rstrip("\n")
            self.tail.append(line)
            if self.match is None and self._rx is not None:
                m = self._rx.search(line)
                if m:
                    self.match = m
                    self.ready.set()
        self._log.close()
        self.ready.set()  # exited: wake whoever waits for readiness

    def wait_ready(self) -> re.Match[str] | None:
        if self._rx is None:
            return None
        if not self.ready.wait(self.spec.timeout_s):
            raise ChildFailed(f"{self.spec.name} not ready within {self.spec.timeout_s:g} s "
                              f"(no line matching {self.spec.ready!r}); its log: "
                              f"{self.log_path}\n" + self.last_lines())
        if self.match is None:
            code = self.popen.wait()
            raise ChildFailed(f"{self.spec.name} exited with code {code} before it was "
                              f"ready; its log: {self.log_path}\n" + self.last_lines())
        return self.match

    def last_lines(self, n: int = 12) -> str:
        return "\n".join(f"  {self.spec.name}| {line}" for line in list(self.tail)[-n:])

    def join(self, timeout_s: float = 5.0) -> None:
        """Wait for the reader to finish the log (after the child exited)."""
        self._reader.join(timeout_s)

    @property
    def alive(self) -> bool:
        return self.popen.poll() is None

    def signal_group(self, sig: int) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.pgid, sig)

    def group_alive(self) -> bool:
        """Is any process of the child's group still there (not only the leader)?"""
        try:
            os.killpg(self.pgid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True


class Supervisor:
    def __init__(self, log_dir: Path, env: dict[str, str] | None = None) -> None:
        self.log_dir = log_dir
        self.env = dict(os.environ if env is None else env)
        self.env.setdefault("PYTHONUNBUFFERED", "1")
        self.children: list[Child] = []

    def start(self, spec: ChildSpec) -> Child:
        """Start ``spec`` and wait until it is ready (see :attr:`Child.match`)."""
        child = Child(spec, self.log_dir, self.env)
        self.children.append(child)
        log.debug("started %s (pid %d, process group %d)", spec.name, child.popen.pid,
                 child.pgid)
        child.wait_ready()
        return child

    def restart(self, child: Child) -> Child:
        """Start a finished child's spec again (its group must be empty); waits ready."""
        child.signal_group(signal.SIGKILL)  # anything its leader left behind
        child.join()
        fresh = Child(child.spec, self.log_dir, self.env, append=True)
        self.children[self.children.index(child)] = fresh
        log.debug("restarted %s (pid %d)", child.spec.name, fresh.popen.pid)
        fresh.wait_ready()
        return fresh

    def first_dead(self) -> Child | None:
        return next((c for c in self.children if not c.alive), None)

    def stop_all(self, timeout_s: float = 10.0) -> dict[str, int]:
        """SIGTERM every group (newest first), SIGKILL what outlives ``timeout_s``;
        returns each child's exit code."""
        for child in reversed(self.children):
            if child.alive:
                child.signal_group(signal.SIGTERM)
                try:
                    child.popen.wait(timeout_s)
                except subprocess.TimeoutExpired:
                    log.warning("%s ignored SIGTERM for %g s: killing its group",
                                child.spec.name, timeout_s)
                    child.signal_group(signal.SIGKILL)
                    child.popen.wait(timeout_s)
        deadline = time.monotonic() + timeout_s
        for child in self.children:  # stragglers in a group whose leader has exited
            while child.group_alive() and time.monotonic() < deadline:
                child.signal_group(signal.SIGTERM)
                time.sleep(0.05)  # a group emptying has no event to wait on
            if child.group_alive():
                child.signal_group(signal.SIGKILL)
        return {c.spec.name: c.popen.returncode for c in self.children}

    def pgids(self) -> Sequence[int]:
        return [c.pgid for c in self.children]
