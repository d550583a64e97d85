"""The grip scenario's pilot, servo thread safety and the `seaskin-sim grip` command."""

from __future__ import annotations

import csv
import json
import subprocess
import threading
from pathlib import Path

import numpy as np
from seaskin_sim.scenarios import grip
from support import script

RATE = 500.0


def _run_all(sc: grip.GripScenario, servo: list[tuple[float, int]]) -> None:
    """Generate the whole scenario in 0.5 s chunks, sending each command on time."""
    t = np.arange(0.0, sc.duration or 0.0, 1.0 / RATE)
    cmds = sorted(servo)
    for i in range(0, len(t), 250):
        while cmds and cmds[0][0] <= t[i]:
            sc.set_servo(*cmds.pop(0))
        sc.conditions(t[i:i + 250])


def test_the_pilots_opening_overrides_external_servo_commands(tmp_path: Path) -> None:
    sc = grip.build(nodes=2, seed=7, grasps=8, slip_fraction=1.0, rotational_fraction=0.0,
                    opening_fraction=1.0, vibration=0.0)
    openings = [p for p in sc.plans if p.driver == "opening"]
    assert len(openings) == len(sc.plans) and all(p.pilot is not None for p in openings)
    # an assist squeezing hard before, during (ignored) and after the pilot's opening
    servo = []
    for p in openings:
        assert p.pilot is not None
        t0, t1 = p.pilot
        servo += [(p.t_hold, 1900), (t0 + 0.5 * (t1 - t0), 1900), (t1 + 0.2, 1900)]
    _run_all(sc, servo)
    assert len(sc.servo_log) == len(servo)
    for g, p in enumerate(openings):
        assert p.pilot is not None
        t_after = sc.servo_log[3 * g + 2][0]  # when the last command took effect
        t0, t1 = p.pilot
        inside = np.linspace(t0 + 0.05, t1 - 0.01, 50)
        assert bool(np.all(sc.pilot_active(inside)))
        assert not bool(sc.pilot_active(t0 - 0.01)) and not bool(sc.pilot_active(t1))
        pwm = sc.pwm_at(inside)
        assert np.all(pwm <= p.pwm) and pwm[-1] < p.pwm  # the pilot's ramp, not 1900
        assert float(sc.pwm_at(t0 - 0.01)) == 1900.0  # the assist held before
        assert float(sc.pwm_at(t1 + 0.1)) == p.pwm  # the pilot closed again
        assert t_after >= t1 and float(sc.pwm_at(t_after)) == 1900.0  # the assist again
    assert sc.servo_overridden == len(openings)
    slips, grasps = grip.write_truth(sc, tmp_path)
    rows = list(csv.DictReader(grasps.read_text().splitlines()))
    assert all(r["pilot"] == "1" and r["driver"] == "opening" for r in rows)
    for r, p in zip(rows, openings, strict=True):
        assert p.pilot is not None
        assert abs(float(r["t_pilot_start"]) - p.pilot[0]) < 1e-5
        assert abs(float(r["t_pilot_end"]) - p.pilot[1]) < 1e-5
    back = grip.read_slips(slips)
    assert back and all(r["pilot"] == 1 for r in back)  # slid while the pilot opened


def test_pilot_column_is_zero_where_the_pilot_does_not_command(tmp_path: Path) -> None:
    sc = grip.build(nodes=1, seed=3, grasps=8, slip_fraction=1.0, rotational_fraction=0.3,
                    opening_fraction=0.0, vibration=0.0)
    assert not any(p.driver == "opening" for p in sc.plans)
    _run_all(sc, [])
    slips, grasps = grip.write_truth(sc, tmp_path)
    assert all(r["pilot"] == 0 for r in grip.read_slips(slips))
    rows = list(csv.DictReader(grasps.read_text().splitlines()))
    assert all(r["pilot"] == "0" and r["t_pilot_start"] == "" for r in rows)


def test_opening_fraction_sets_the_share_of_openings() -> None:
    def share(f: float | None) -> tuple[float, list[str]]:
        kw = {} if f is None else {"opening_fraction": f}
        sc = grip.build(nodes=2, seed=1, grasps=400, slip_fraction=1.0,
                        rotational_fraction=0.0, **kw)
        drivers = [p.driver for p in sc.plans]
        return drivers.count("opening") / len(drivers), drivers

    default, d0 = share(None)
    assert share(0.25)[1] == d0  # the default is today's 0.25
    assert 0.18 < default < 0.32
    half, _ = share(0.6)
    assert 0.52 < half < 0.68
    none, drivers = share(0.0)
    assert none == 0.0 and {"pulse", "pull"} == set(drivers)


def test_set_servo_from_another_thread_while_simulating() -> None:
    sc = grip.build(nodes=2, seed=2, grasps=3, slip_fraction=0.0, vibration=0.0)
    n = 2000
    sent: list[tuple[float, int]] = []
    go = threading.Event()

    def link() -> None:  # the MAVLink thread: commands as fast as it can
        go.wait(5)
        for k in range(n):
            sent.append((sc.set_servo(sc.horizon, 1500 + k % 400), 1500 + k % 400))

    th = threading.Thread(target=link)
    th.start()
    go.set()
    t = np.arange(0.0, sc.duration or 0.0, 1.0 / RATE)
    for i in range(0, len(t), 50):
        pwm = sc.pwm_at(t[i:i + 50])
        assert np.all((pwm >= 1100) & (pwm <= 1900))
        sc.conditions(t[i:i + 50])
    th.join(10)
    assert not th.is_alive()
    assert sorted(sc.servo_log) == sorted(sent) and len(sc.servo_log) == n
    last_t = max(c[0] for c in sent)
    last = [p for tt, p in sent if tt == last_t][-1]
    assert float(sc.pwm_at(last_t)) == last


def _sim(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run([script("seaskin-sim"), "grip", *args], check=check,
                          capture_output=True, text=True, timeout=120)


def test_bench_needs_no_out_and_prints_grasps_per_second() -> None:
    out = _sim("--bench", "--grasps", "3", "--bench-framed", "2", "--fingers", "1")
    fig = json.loads(out.stdout.strip().splitlines()[-1])
    assert fig["physics_grasps"] == 3 and fig["framed_grasps"] == 2
    for key in ("physics", "framed"):
        assert fig[f"{key}_sim_s_per_wall_s"] > 0 and fig[f"{key}_grasps_per_wall_s"] > 0
        assert fig[f"{key}_simulated_s"] > 10.0
    err = _sim(check=False)
    assert err.returncode != 0 and "--out" in err.stderr
    assert "Traceback" not in err.stderr and len(err.stderr.strip().splitlines()) == 1


def test_plot_draws_a_png(tmp_path: Path) -> None:
    from seaskin_sim.commands.grip import plot_slips

    path = tmp_path / "slip.png"
    drawn = plot_slips(path, fingers=1, seed=0, grasps=4)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 20_000
    kinds = {s["kind"] for s in drawn["slips"]}
    assert "linear" in kinds
    for s in drawn["slips"]:
        assert s["t_incipient"] <= s["t_onset"] < s["t_end"]
