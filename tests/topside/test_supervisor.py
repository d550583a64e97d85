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
