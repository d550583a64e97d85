"""A child process whose output lines a test can await (with a deadline, not a sleep)."""

from __future__ import annotations

import queue
import re
import subprocess
import threading
import time
from collections.abc import Sequence

from support import stop_process


class Proc:
    def __init__(self, cmd: Sequence[str], *, new_session: bool = False) -> None:
        self.cmd = list(cmd)
        self.popen = subprocess.Popen(self.cmd, stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, text=True, bufsize=1,
                                      start_new_session=new_session)
        self.lines: list[str] = []
        self._q: queue.Queue[str | None] = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.popen.stdout is not None
        for line in self.popen.stdout:
            self._q.put(line.rstrip("\n"))
        self._q.put(None)

    def wait_for(self, pattern: str, timeout: float = 30.0) -> re.Match[str]:
        """The first new line matching ``pattern``; raises with the output on timeout."""
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no line matching {pattern!r} within {timeout}s from "
                                   f"{self.cmd[:3]}:\n" + "\n".join(self.lines[-40:]))
            try:
                line = self._q.get(timeout=left)
            except queue.Empty:
                continue
            if line is None:
                raise RuntimeError(f"{self.cmd[:3]} exited ({self.popen.wait()}) before "
                                   f"{pattern!r}:\n" + "\n".join(self.lines[-40:]))
            self.lines.append(line)
            m = rx.search(line)
            if m:
                return m

    def drain(self) -> list[str]:
        """Every line read so far (including ones not awaited)."""
        while True:
            try:
                line = self._q.get_nowait()
            except queue.Empty:
                return self.lines
            if line is None:
                return self.lines
            self.lines.append(line)

    def stop(self) -> int:
        stop_process(self.popen)  # type: ignore[arg-type]
        self._reader.join(5)
        return self.popen.returncode

    def __enter__(self) -> Proc:
        return self

    def __exit__(self, *_: object) -> None:
        self.stop()
