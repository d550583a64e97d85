"""Console scripts that used Zenoh end cleanly even with a Zenoh callback still in flight.

Left to the interpreter's finalization, a Zenoh (Rust) thread inside a Python callback
either hangs the exit or aborts it ("FATAL: exception not rethrown", exit −6: seen in the
demo's monitor). ``exit_process`` runs the exit handlers and ends the process instead.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from importlib.metadata import entry_points

import pytest

_SCRIPT = textwrap.dedent("""
    import atexit, sys, threading, time
    from seaskin_gateway.cli_support import exit_process
    from seaskin_gateway.zenoh_conf import ZenohSettings

    session = ZenohSettings(mode="peer", listen=("tcp/127.0.0.1:0",)).open()
    inside = threading.Event()

    def slow(sample):
        inside.set()
        time.sleep(1.0)  # gives up the GIL: wakes up while the main thread exits

    sub = session.declare_subscriber("exit-test/**", slow)
    session.put("exit-test/x", b"1")
    assert inside.wait(10), "the callback never ran"
    atexit.register(lambda: print("exit handler ran", flush=True))
    print("leaving", flush=True)
    if sys.argv[1] == "exit_process":
        exit_process(3)
    sys.exit(3)
""")


def _run(how: str, timeout: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", _SCRIPT, how], capture_output=True,
                          text=True, timeout=timeout)


def test_exit_process_ends_with_the_code_and_runs_exit_handlers() -> None:
    r = _run("exit_process", timeout=30)
    assert r.returncode == 3, r.stderr
    assert r.stdout.splitlines() == ["leaving", "exit handler ran"]


def test_without_it_the_exit_hangs_or_aborts() -> None:
    """The defect exit_process avoids (if Zenoh fixes it, this test says so)."""
    try:
        r = _run("sys.exit", timeout=8)
    except subprocess.TimeoutExpired:
        return  # finalization waited on the callback thread
    if r.returncode == 3:
        pytest.xfail("this Zenoh version finalizes cleanly with a callback in flight")
    assert r.returncode < 0, (r.returncode, r.stderr)


@pytest.mark.parametrize("script", ["seaskin-gateway", "seaskin-sim", "seaskin-host"])
def test_console_scripts_end_through_exit_process(script: str) -> None:
    (ep,) = [e for e in entry_points(group="console_scripts") if e.name == script]
    fn = ep.load()
    assert fn.__qualname__ == "console.<locals>.entry", ep.value
