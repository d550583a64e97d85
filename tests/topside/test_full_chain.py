"""The whole chain, no stand-ins: ``seaskin-host demo`` with the real simulator, gateway
(and its shipped model), router, CAN server and dashboard, driven in headless Chromium.

One demo run serves every check (starting the chain costs most of the time): an
injected overload shows within 1 s, tare is refused while that overload holds the finger
in contact, values change during a contact, MAVLink reaches its sink, and on Ctrl-C
(SIGINT) the demo exits 0 with no process left in any group it started. A second real
gateway on the same router, beside the first (slow: a second demo and gateway start;
fake gateways side by side are in test_dashboard), and ``--duration`` are tested on their own.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import time
import tomllib
from pathlib import Path
from typing import Any

import pytest
from seaskin_host.topside import toml_out
from support import ROOT, free_port, free_udp_port, script

from .browser import dashboard, field_text, panel, wait_field
from .procs import Proc
from .test_supervisor import group_members

pytestmark = pytest.mark.browser

SHIPPED_MODEL = ROOT / "models" / "seed7-cnn"


def model_args() -> list[str]:
    """The demo runs the shipped model; SEASKIN_TEST_MODEL=DIR tries another one."""
    other = os.environ.get("SEASKIN_TEST_MODEL")
    if other:
        return ["--model", other]
    if not (SHIPPED_MODEL / "card.json").exists():
        pytest.skip(f"no shipped model in {SHIPPED_MODEL} (the host tools train it)")
    return []

# The injected overloads: simulator time (which lags the wall clock on a loaded machine,
# so the alarm latency is measured from the overloaded sample's own bus time), each in a
# grasp's hold (the third's 13.0–15.4 s, the sixth's 28.9–31.3 s). The page must be live
# before one starts, or its first wrench of f0 already carries the flag and no onset is
# seen: a Chromium start on a loaded machine has taken 8–13 s, so the second is there for
# a late page. The gateway once lagged 0.6–0.9 s here: Zenoh back-pressure from the
# top-side's subscriber, which [zenoh] congestion = "drop" (the default) removed.
OVERLOADS_AT_S = (13.3, 29.2)
OVERLOAD_S = 6.0  # each holds the finger in contact for 6 s, past its grasp's release: a
# tare clicked as soon as the page shows one reaches the gateway in contact even when the
# page lags by seconds (a grasp alone holds ~3 s, and a click after its release applies)


def grasp_demo(workdir: Path, mav_port: int, model: list[str], *extra: str) -> list[str]:
    """``seaskin-host demo`` streaming grasps, on free ports, without its Foxglove server
    (tested on its own: test_foxglove_*), MAVLink to ``mav_port``."""
    return [script("seaskin-host"), "demo", "--port", "0", "--router-port", str(free_port()),
            "--mavlink", f"udpout:127.0.0.1:{mav_port}", "--scenario", "grasp",
            "--foxglove-port", "-1", "--workdir", str(workdir), *model, *extra]


@pytest.mark.serial  # a wall-clock bound: alone, after the parallel pass
def test_demo_full_chain(tmp_path: Path, artifacts: Path) -> None:
    model = model_args()
    mav = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    mav_port = free_udp_port()
    mav.bind(("127.0.0.1", mav_port))
    mav.settimeout(5.0)
    faults = [a for at in OVERLOADS_AT_S for a in (
        "--fault", f"overload:start={at},duration={OVERLOAD_S:g},ramp=0,fz=45,node=0")]
    cmd = grasp_demo(tmp_path, mav_port, model,
                     "--fingers", "1",  # the test's own load: the 1 s bound holds on 2 cores
                     *faults)
    with Proc(cmd) as demo:
        # the dashboard is up before the simulator starts: open it at once
        url = demo.wait_for(r"demo: dashboard up at (http://\S+)", 120).group(1)
        with dashboard(url, 1, height=1250) as page:
            check_overload_within_a_second(page)
            check_tare_refused_in_contact(page)  # at once: the overload holds the contact
            check_values_change_in_a_contact(page)
            page.screenshot(path=str(artifacts / "dashboard_demo.png"), full_page=True)

        pgids = [int(p) for p in demo.wait_for(r"demo: process groups ([\d ]+)",
                                                 10).group(1).split()]
        assert len(pgids) == 5  # router, can, gateway, monitor, sim
        demo.wait_for(r"demo: running until Ctrl-C", 10)
        packet, _ = mav.recvfrom(4096)
        assert packet[0] == 0xFD  # MAVLink 2 from the gateway's sink

        demo.popen.send_signal(signal.SIGINT)
        code = demo.popen.wait(30)
        out = "\n".join(demo.drain())
    assert code == 0, out
    assert "demo: SIGINT: stopping" in out
    assert re.search(r"demo: stopped router \(0\)", out), out
    assert all(group_members(p) == [] for p in pgids), out
    assert all(not os.path.exists(f"/proc/{p}") or group_members(p) == [] for p in pgids)


def read_fz(page: Any, finger: str) -> float:
    text = field_text(page, "rov1", finger, "fz")
    return float(text) if text not in ("–", "") else float("nan")


def check_values_change_in_a_contact(page: Any) -> None:
    wait_field(page, "rov1", "f0", "contact", "t !== 'contact'", timeout_ms=20000)
    wait_field(page, "rov1", "f0", "contact", "t === 'contact'", timeout_ms=20000)
    first = read_fz(page, "f0")
    wait_field(page, "rov1", "f0", "fz", f"Math.abs(parseFloat(t) - {first}) > 0.5",
               timeout_ms=10000)


def check_tare_refused_in_contact(page: Any) -> None:
    """Clicked as soon as the page showed an overload's onset (the finger in contact for
    seconds more at the gateway), tare comes back refused, saying why."""
    alarms = f'{panel("rov1", "f0")} [data-field="alarms"]'
    page.click(f'{panel("rov1", "f0")} [data-action="tare"]')
    try:
        wait_field(page, "rov1", "f0", "tare", "t.startsWith('refused')", timeout_ms=5000)
    except Exception:  # playwright's TimeoutError: say what the page showed instead
        pytest.fail(f"no refused tare within 5 s: tare shows "
                    f"{field_text(page, 'rov1', 'f0', 'tare')!r}, contact "
                    f"{field_text(page, 'rov1', 'f0', 'contact')!r}, alarms "
                    f"{page.inner_text(alarms)!r}")
    assert "in contact" in field_text(page, "rov1", "f0", "tare")


def check_overload_within_a_second(page: Any) -> None:
    """From the first overloaded sample on the bus to the alarm on the screen: < 1 s.

    The page logs every alarm onset it shows (whenever it happens, whatever the test
    was looking at then): the overload's must be there, shown live and standing out."""
    find = ("() => window.seaskinAlarmOnsets.filter("
            "o => o.vehicle === 'rov1' && o.finger === 'f0' && o.alarm === 'overload')")
    try:
        page.wait_for_function(f"({find})().length > 0", timeout=45000)
    except Exception:  # playwright's TimeoutError: say what the page saw instead
        seen = page.evaluate("() => window.seaskinAlarmOnsets.map(o => o.alarm)")
        pytest.fail(f"no overload onset on the page within 45 s; it saw {len(seen)} onsets "
                    f"({sorted(set(seen))}), alarms now "
                    f"{field_text(page, 'rov1', 'f0', 'alarms')!r}")
    onset = page.evaluate(find)[0]
    assert abs(onset["sample_t"] - time.time()) < 120  # the bus clock is a wall clock
    latency = onset["shown_at"] - onset["sample_t"]
    legs = (f"bus to gateway publication {onset['t_pub'] - onset['sample_t']:.3f} s, "
            f"to the dashboard's batch {onset['served_at'] - onset['t_pub']:.3f} s, "
            f"to the screen {onset['shown_at'] - onset['served_at']:.3f} s")
    print(f"overload alarm latency {latency:.3f} s ({legs})")
    assert 0 <= latency < 1.0, f"overload shown {latency:.3f} s after its sample ({legs})"
    assert "alarm" in onset["shown_as"].split() and "overload" in onset["shown_text"]


def run_demo_for(seconds: float, workdir: Path) -> None:
    """``seaskin-host demo --duration S`` (the default dive) exits 0, leaving nothing."""
    cmd = [script("seaskin-host"), "demo", "--duration", f"{seconds:g}", "--port", "0",
           "--router-port", "0", "--mavlink", f"udpout:127.0.0.1:{free_udp_port()}",
           "--workdir", str(workdir), *model_args()]
    with Proc(cmd) as demo:
        pgids = [int(p) for p in demo.wait_for(r"demo: process groups ([\d ]+)",
                                                 120).group(1).split()]
        demo.wait_for(rf"demo: running for {seconds:g} s", 10)
        started = time.monotonic()
        code = demo.popen.wait(seconds + 60)
        ran = time.monotonic() - started
        out = "\n".join(demo.drain())
    assert code == 0, out
    assert seconds - 0.5 < ran < seconds + 15, ran
    assert "scenario 'dive' with 3 fingers" in out
    assert re.search(r"demo: stopped router \(0\), can \(-?\d+\), gateway \(0\), "
                     r"monitor \(0\), foxglove \(0\), sim \(0\)", out), out
    assert all(group_members(p) == [] for p in pgids), out


@pytest.mark.slow  # the chain's start-up dominates; Ctrl-C, tested above, stops the same way
def test_demo_duration_stops_by_itself(tmp_path: Path) -> None:
    run_demo_for(4, tmp_path)


@pytest.mark.slow
def test_make_demo_duration_20(tmp_path: Path) -> None:
    run_demo_for(20, tmp_path)


@pytest.mark.slow  # a second chain start-up; two fake gateways side by side: test_dashboard
def test_a_second_real_gateway_appears_beside_the_first(tmp_path: Path,
                                                        artifacts: Path) -> None:
    """A second vehicle's gateway on the demo's router (and, here, its bus)."""
    cmd = grasp_demo(tmp_path, free_udp_port(), model_args())
    with Proc(cmd) as demo:
        url = demo.wait_for(r"demo: dashboard up at (http://\S+)", 120).group(1)
        with dashboard(url, 3, height=1250) as page:
            config = tomllib.loads((tmp_path / "gateway.toml").read_text())
            config["gateway"]["vehicle"] = "rov2"
            config["mavlink"]["enabled"] = False
            config.setdefault("grip", {})["assist"] = "off"  # no MAVLink: nothing to advise
            path = tmp_path / "rov2.toml"
            path.write_text(toml_out.dumps(config))
            with Proc([script("seaskin-gateway"), "run", "--config", str(path)]) as rov2:
                rov2.wait_for(r"seaskin-gateway: running: vehicle rov2", 60)
                page.wait_for_function("document.querySelectorAll("
                                       "'[data-vehicle=\"rov2\"][data-finger]').length === 3",
                                       timeout=20000)
                wait_field(page, "rov2", "f0", "fz", "t !== '–'", timeout_ms=10000)
                box1 = page.locator('section[data-vehicle="rov1"]').bounding_box()
                box2 = page.locator('section[data-vehicle="rov2"]').bounding_box()
                assert box2["x"] >= box1["x"] + box1["width"] - 1
                assert abs(box2["y"] - box1["y"]) < 5
                page.screenshot(path=str(artifacts / "dashboard_two_gateways.png"),
                                full_page=True)
        demo.popen.send_signal(signal.SIGINT)
        assert demo.popen.wait(30) == 0, "\n".join(demo.drain())
