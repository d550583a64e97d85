"""The demo's supervisor: readiness on printed lines, and no process left behind."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from seaskin_host.topside.supervisor import ChildFailed, ChildSpec, Supervisor


def group_members(pgid: int) -> list[int]:
    """Every live process whose process group is ``pgid`` (from /proc)."""
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if fields[0] != "Z" and int(fields[2]) == pgid:
            pids.append(int(entry))
    return pids


def test_stop_all_ends_children_and_grandchildren(tmp_path: Path) -> None:
    sup = Supervisor(tmp_path)
    a = sup.start(ChildSpec("a", ("sh", "-c", "sleep 300 & sleep 300 & echo up $$; wait"),
                            r"up (\d+)"))
    b = sup.start(ChildSpec("stubborn", ("sh", "-c", "trap '' TERM; echo ready; "
                                         "while :; do sleep 0.1; done"), r"ready",
                            timeout_s=10))
    assert a.match is not None and int(a.match.group(1)) == a.popen.pid
    assert len(group_members(a.pgid)) == 3  # the shell and its two sleeps
    assert group_members(b.pgid)
    codes = sup.stop_all(timeout_s=1.0)
    assert set(codes) == {"a", "stubborn"}
    assert codes["stubborn"] == -9  # ignored SIGTERM, so it was killed
    assert group_members(a.pgid) == [] and group_members(b.pgid) == []
    assert "up" in (tmp_path / "a.log").read_text()


def test_a_child_that_dies_before_ready_is_reported_with_its_output(tmp_path: Path) -> None:
    sup = Supervisor(tmp_path)
    with pytest.raises(ChildFailed, match=r"(?s)exited with code 3 before it was ready.*"
                                          r"no such model"):
        sup.start(ChildSpec("gw", ("sh", "-c", "echo no such model; exit 3"), r"running"))
    sup.stop_all()


def test_a_child_that_never_gets_ready_times_out(tmp_path: Path) -> None:
    sup = Supervisor(tmp_path)
    with pytest.raises(ChildFailed, match=r"not ready within 0\.5 s"):
        sup.start(ChildSpec("slow", ("sleep", "30"), r"ready", timeout_s=0.5))
    pgid = sup.pgids()[0]
    sup.stop_all(timeout_s=2)
    assert group_members(pgid) == []


def test_a_finished_child_restarts_with_its_log_appended(tmp_path: Path) -> None:
    sup = Supervisor(tmp_path)
    first = sup.start(ChildSpec("sim", ("sh", "-c", "echo streaming $$"), r"streaming (\d+)"))
    first.popen.wait(10)
    assert sup.first_dead() is first
    again = sup.restart(first)
    assert again.match is not None and int(again.match.group(1)) == again.popen.pid
    assert sup.children == [again] and again.popen.pid != first.popen.pid
    again.popen.wait(10)
    sup.stop_all()
    log = (tmp_path / "sim.log").read_text().split()
    assert log == ["streaming", str(first.popen.pid), "streaming", str(again.popen.pid)]


def test_children_end_when_the_supervisor_is_killed(tmp_path: Path) -> None:
    """SIGKILL leaves no cleanup to do; the children still get SIGTERM (setpriv)."""
    import shutil
    import subprocess
    import sys
    import time

    if not shutil.which("setpriv"):
        pytest.skip("util-linux setpriv is not installed")
    code = ("import sys, pathlib\n"
            "from seaskin_host.topside.supervisor import ChildSpec, Supervisor\n"
            "sup = Supervisor(pathlib.Path(sys.argv[1]))\n"
            "c = sup.start(ChildSpec('a', ('sleep', '300'), None))\n"
            "print(c.pgid, flush=True)\n"
            "sys.stdin.read()\n")
    boss = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    assert boss.stdout is not None
    pgid = int(boss.stdout.readline())
    assert group_members(pgid)
    boss.kill()
    boss.wait(10)
    deadline = time.monotonic() + 10
    while group_members(pgid) and time.monotonic() < deadline:
        time.sleep(0.05)  # the kernel delivers the parent-death signal; nothing to await
    assert group_members(pgid) == []
