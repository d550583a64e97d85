"""core/assist.py with plain inputs: times given, grip columns built by hand."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
from seaskin_gateway.core.assist import Advice, GripAssist, ServoCommand
from seaskin_gateway.core.flags import BIT
from seaskin_gateway.core.gateway_config import GripConfig
from seaskin_gateway.core.grip import GraspState, GripColumns, GripEvent, SlipKind
from seaskin_gateway.core.types import Flag

SERVO = GripConfig(assist="servo", servo_channel=9, pwm_open_us=1100, pwm_closed_us=1900,
                   pwm_step_us=25, rate_hz=10.0, force_ceiling_n=12.0, low_margin=0.2,
                   link_timeout_s=3.0, settle_s=1.0)


def rows(states, margins, slips=None, fz=None, flags=0):
    """One row per finger (finger k = row k)."""
    n = len(states)
    slips = slips or [SlipKind.NONE] * n
    fz = fz or [5.0] * n
    grip = GripColumns(np.array(states, np.int8), np.array(margins, float),
                       np.zeros(n), np.array(slips, np.int8))
    w = np.zeros((n, 4))
    w[:, 2] = -np.asarray(fz, float)  # the sign does not matter: |fz|
    return np.arange(n, dtype=np.int64), w, np.full(n, flags, np.int64), grip


def armed(cfg=SERVO, pwm=1500, t=0.0):
    a = GripAssist(cfg, ["f0", "f1"], stale_s=0.1)
    a.heartbeat(t)
    a.servo_output(t, pwm)
    a.step(t, *rows([GraspState.FREE] * 2, [np.nan] * 2))
    assert a.status.state == "armed", a.status
    return a


def servo_cmds(actions):
    return [x for x in actions if isinstance(x, ServoCommand)]


HOLD, SLIP = GraspState.HOLDING, GraspState.SLIPPING


def test_waits_for_the_heartbeat_and_the_servo_position() -> None:
    a = GripAssist(SERVO, ["f0", "f1"])
    assert a.status.state == "stood_down" and "heartbeat" in a.status.reason
    assert servo_cmds(a.step(0.0, *rows([SLIP, HOLD], [0.0, 0.9]))) == []
    a.heartbeat(0.1)
    assert servo_cmds(a.step(0.1, *rows([SLIP, HOLD], [0.0, 0.9]))) == []  # pwm unknown
    assert "unknown" in a.status.reason
    a.servo_output(0.15, 1400)
    (cmd,) = servo_cmds(a.step(0.2, *rows([SLIP, HOLD], [0.0, 0.9])))
    assert (cmd.channel, cmd.pwm_us) == (9, 1425) and "f0 slipping" in cmd.reason


def test_steps_bounded_rate_limited_and_only_while_slipping_or_low() -> None:
    a = armed(pwm=1300)
    got = []
    for i in range(40):  # 2 s of turns every 50 ms, slipping all along
        t = 1.0 + 0.05 * i
        got += servo_cmds(a.step(t, *rows([SLIP, HOLD], [0.0, 0.9], fz=[1.0, 1.0])))
    assert len(got) == 20  # 10 a second at most
    pwms = [1300] + [c.pwm_us for c in got]
    assert all(0 < b - p <= 25 for p, b in itertools.pairwise(pwms))
    assert all(b.t - p.t >= 0.1 - 1e-9 for p, b in itertools.pairwise(got))
    assert a.status.state == "active"
    # holding with a good margin: no more commands; a low margin: commands again
    a.heartbeat(3.9)
    assert servo_cmds(a.step(4.0, *rows([HOLD, HOLD], [0.8, 0.9]))) == []
    (c,) = servo_cmds(a.step(4.2, *rows([HOLD, HOLD], [0.8, 0.1])))
    assert "f1 grip margin 0.10" in c.reason
    # an incipient slip event counts too
    (c,) = servo_cmds(a.step(4.4, *rows([HOLD, HOLD], [0.8, 0.9]),
                             events=[GripEvent(0, 4.39, "incipient")]))
    assert c.reason == "f0 incipient slip"
    # toward closed only up to pwm_closed_us
    b = armed(pwm=1890)
    (c,) = servo_cmds(b.step(1.0, *rows([SLIP, HOLD], [0.0, 0.9])))
    assert c.pwm_us == 1900
    assert servo_cmds(b.step(2.0, *rows([SLIP, HOLD], [0.0, 0.9]))) == []


def test_closing_toward_a_lower_pwm() -> None:
    a = armed(replace(SERVO, pwm_open_us=1900, pwm_closed_us=1100), pwm=1500)
    (c,) = servo_cmds(a.step(1.0, *rows([SLIP, HOLD], [0.0, 0.9])))
    assert c.pwm_us == 1475


def test_the_ceiling_stops_squeezing_and_backs_off() -> None:
    a = armed()
    (c,) = servo_cmds(a.step(1.0, *rows([SLIP, HOLD], [0.0, 0.9], fz=[8.0, 5.0])))
    assert c.pwm_us == 1525
    assert servo_cmds(a.step(1.2, *rows([SLIP, HOLD], [0.0, 0.9], fz=[8.0, 12.0]))) == []
    (c,) = servo_cmds(a.step(1.4, *rows([SLIP, HOLD], [0.0, 0.9], fz=[8.0, 12.5])))
    assert c.pwm_us == 1500 and "back off" in c.reason
    # never below where it took over
    assert servo_cmds(a.step(1.6, *rows([SLIP, HOLD], [0.0, 0.9], fz=[8.0, 12.5]))) == []


def test_the_step_is_cut_so_as_not_to_pass_the_ceiling() -> None:
    a = armed()
    (c1,) = servo_cmds(a.step(1.0, *rows([SLIP, HOLD], [0.0, 0.9], fz=[8.0, 5.0])))
    # the first step raised fz by 2.5 N: 0.1 N/µs; up to 90 % of the ceiling (10.8 N)
    # 0.3 N are left → 3 µs
    (c2,) = servo_cmds(a.step(1.2, *rows([SLIP, HOLD], [0.0, 0.9], fz=[10.5, 5.0])))
    assert (c1.pwm_us, c2.pwm_us) == (1525, 1528)


def test_the_pilots_squeeze_gives_the_line_the_assist_never_aims_past() -> None:
    # 9.75 N at 1490 µs: 0.025 N per µs from open (1100); an estimate that lags (it
    # stays at 9.75 N) must not let the assist squeeze on: 10.8 N is 1532 µs
    a = armed(pwm=1490)
    got = []
    for i in range(30):
        got += servo_cmds(a.step(1.0 + 0.1 * i, *rows([SLIP, HOLD], [0.0, 0.9],
                                                       fz=[9.75, 9.0])))
    assert max(c.pwm_us for c in got) == 1532
    assert 0.025 * (1532 - 1100) <= 12.0


def test_a_pilot_command_stands_it_down_until_the_grasp_ends_and_settles() -> None:
    a = armed()
    assert servo_cmds(a.step(1.0, *rows([SLIP, HOLD], [0.0, 0.9])))
    acts = a.pilot(1.05, "DO_SET_SERVO from 255/190")
    assert a.status.state == "stood_down" and "pilot" in a.status.reason
    assert any(isinstance(x, Advice) and "stood down" in x.text for x in acts)
    for i in range(40):  # still slipping, the link fine: nothing
        a.heartbeat(1.1 + 0.05 * i)
        assert servo_cmds(a.step(1.1 + 0.05 * i, *rows([SLIP, HOLD], [0.0, 0.9]))) == []
    # the grasp ends, but the pilot's last command is recent: still down
    a.pilot(3.2, "DO_SET_SERVO from 255/190")
    a.step(3.3, *rows([GraspState.RELEASED, GraspState.FREE], [np.nan] * 2))
    a.step(3.35, *rows([GraspState.FREE] * 2, [np.nan] * 2))
    assert a.status.state == "stood_down"
    a.heartbeat(4.3)
    a.step(4.3, *rows([GraspState.FREE] * 2, [np.nan] * 2))
    assert a.status.state == "armed"


def test_a_pilot_command_while_idle_needs_only_to_settle() -> None:
    a = armed()
    a.pilot(1.0, "DO_GRIPPER from 255/190")
    a.step(1.5, *rows([HOLD, HOLD], [0.9, 0.9]))
    assert a.status.state == "stood_down"
    a.step(2.1, *rows([HOLD, HOLD], [0.9, 0.9]))
    assert a.status.state == "armed"


def test_servo_output_it_did_not_command_is_the_pilot() -> None:
    a = armed()
    (c,) = servo_cmds(a.step(1.0, *rows([SLIP, HOLD], [0.0, 0.9])))
    assert a.servo_output(1.01, 1500) == []  # the old value, still in flight
    assert a.servo_output(1.05, c.pwm_us) == []  # ours
    a.servo_output(1.08, 1300)
    assert a.status.state == "stood_down" and "1300" in a.status.reason
    assert servo_cmds(a.step(1.2, *rows([SLIP, HOLD], [0.0, 0.9]))) == []


def test_fault_stale_and_lost_link_stand_it_down() -> None:
    for flag, why in ((Flag.SENSOR_FAULT, "sensor fault"), (Flag.STALE, "stale"),
                      (Flag.NO_MODEL, "no model"), (Flag.TAXEL_STUCK, "taxel stuck"),
                      (Flag.TAXEL_DRIFT, "taxel drifting")):
        a = armed()
        assert servo_cmds(a.step(1.0, *rows([SLIP, HOLD], [0.0, 0.9], flags=BIT[flag]))) == []
        assert a.status.state == "stood_down" and why in a.status.reason, flag
        # clear flags, but the grasp is still on: stays down until it ends
        assert servo_cmds(a.step(1.5, *rows([SLIP, HOLD], [0.0, 0.9]))) == []
        a.heartbeat(2.0)
        a.step(2.0, *rows([GraspState.FREE] * 2, [np.nan] * 2))
        assert a.status.state == "stood_down", flag  # free, but not for settle_s yet
        a.heartbeat(3.0)
        a.step(3.0, *rows([GraspState.FREE] * 2, [np.nan] * 2))
        assert a.status.state == "armed", flag
    a = armed()
    assert a.tick(0.05) == [] and a.status.state == "armed"
    a.tick(0.2)  # no samples for > stale_s
    assert a.status.state == "stood_down" and "stale" in a.status.reason
    a = armed()
    for i in range(70):  # samples keep coming, the heartbeat stops at t = 0
        a.step(0.05 * i, *rows([HOLD, HOLD], [0.9, 0.9]))
    assert a.status.state == "stood_down" and "lost link" in a.status.reason


def test_advise_texts_rate_limited_per_finger() -> None:
    cfg = replace(SERVO, assist="advise", advice_interval_s=2.0)
    a = GripAssist(cfg, ["f0", "f1"])
    texts = []
    for i in range(60):  # 3 s
        t = 0.05 * i
        acts = a.step(t, *rows([SLIP, HOLD], [0.0, 0.9],
                               slips=[SlipKind.GROSS, SlipKind.INCIPIENT]))
        assert servo_cmds(acts) == []
        texts += [(x.t, x.text) for x in acts]
    assert texts == [(0.0, "f0 slipping: tighten"), (0.0, "f1 incipient slip: tighten"),
                     (2.0, "f0 slipping: tighten"), (2.0, "f1 incipient slip: tighten")]


def test_off_does_nothing() -> None:
    a = GripAssist(replace(SERVO, assist="off"), ["f0", "f1"])
    a.heartbeat(0.0)
    a.servo_output(0.0, 1500)
    assert a.step(1.0, *rows([SLIP, SLIP], [0.0, 0.0])) == []
    assert a.status.state == "off"


def test_the_default_rate_follows_a_slip_in_the_live_loops_20_ms_turns() -> None:
    # the default rate_hz (20) commands every 50 ms, so a 20 ms turn loop closes at
    # 500 µs a second (a pull rising faster than 10 steps a second could carry slipped
    # on: tuning seed 1 dropped 4 of 20 at 10 Hz, 3 at 20 Hz); still one bounded step
    # at a time
    a = armed(cfg=replace(GripConfig(), assist="servo", servo_channel=9), pwm=1300)
    got = []
    for i in range(50):  # 1 s of 20 ms turns, slipping all along
        t = 1.0 + 0.02 * i
        got += servo_cmds(a.step(t, *rows([SLIP, HOLD], [0.0, 0.9], fz=[1.0, 1.0])))
    assert 16 <= len(got) <= 20, len(got)  # 10 at the former default rate
    assert all(b.t - p.t >= 1.0 / GripConfig().rate_hz - 1e-9
               for p, b in itertools.pairwise(got))
    pwms = [1300] + [c.pwm_us for c in got]
    assert all(0 < b - p <= GripConfig().pwm_step_us for p, b in itertools.pairwise(pwms))


def test_the_force_rise_a_step_showed_is_forgotten_when_the_grasp_ends() -> None:
    """The step cut uses what this grasp's steps did to |fz|: a steep rise in one grasp
    (a stiff object, or the estimate moving with the load) must not cut the next
    grasp's squeeze to a crawl."""
    a = armed(pwm=1300)
    a.step(1.0, *rows([SLIP, HOLD], [0.0, 0.9], fz=[5.0, 5.0]))
    # the step (25 µs) "raised" fz by 5 N: 0.2 N/µs, 0.8 N left below 10.8 N → 4 µs
    (c2,) = servo_cmds(a.step(1.2, *rows([SLIP, HOLD], [0.0, 0.9], fz=[10.0, 5.0])))
    assert c2.pwm_us - 1325 == 4
    a.step(1.5, *rows([GraspState.FREE] * 2, [np.nan] * 2))  # the grasp ends
    assert a.status.state == "armed", a.status
    a.heartbeat(3.0)
    a.step(3.5, *rows([HOLD, HOLD], [0.9, 0.9], fz=[9.0, 9.0]))
    (c3,) = servo_cmds(a.step(3.7, *rows([SLIP, HOLD], [0.0, 0.9], fz=[9.0, 9.0])))
    # the new grasp's first step is a full one (the old 0.2 N/µs would cut it to 9 µs;
    # the line through this squeeze, 9 N at 229 µs from open, leaves 45 µs)
    assert c3.pwm_us - 1329 == 25


# the gripper calibrated (servo_force_n: 20 N per finger at 1900 µs, 0.025 N per µs of
# travel from 1100 µs): the stop is on the force commanded, ceiling / (1 + 0.02) =
# 11.76 N, i.e. 470 µs from open (1570 µs, 11.75 N)
CAL = replace(SERVO, servo_force_n=20.0, servo_force_tolerance=0.02)
CAL_STOP_US = 1570


def squeeze(a, pwm, est, *, turns=40, t0=1.0, states=(SLIP, HOLD)):
    """Slipping turns every 0.1 s with the estimate ``est(pwm)`` per finger (the servo
    follows the assist's commands); the PWMs commanded."""
    got = []
    for i in range(turns):
        t = t0 + 0.1 * i
        a.heartbeat(t)
        for c in servo_cmds(a.step(t, *rows(list(states), [0.0, 0.9], fz=est(pwm)))):
            pwm = c.pwm_us
            got.append(c)
    return got


def test_a_calibrated_gripper_squeezes_past_the_estimates_stop_up_to_the_ceiling() -> None:
    # the estimate reads 11.5 N, above the estimate's stop (12 × 0.9 = 10.8 N), as it
    # does when one finger's fz moves with a pull's shear: the force commanded
    # (10.5 N at 1520 µs) is the bound, and it squeezes on up to 11.75 N, never past
    a = armed(CAL, pwm=1520)
    got = squeeze(a, 1520, lambda pwm: [11.5, 11.5])
    assert got and max(c.pwm_us for c in got) == CAL_STOP_US
    assert 0.025 * (CAL_STOP_US - 1100) <= 12.0 / 1.02
    assert "at the ceiling (commanded 11.75 of 12 N)" in a.status.reason
    # the estimate alone (no calibration) stops at once on the same readings
    b = armed(SERVO, pwm=1520)
    assert squeeze(b, 1520, lambda pwm: [11.5, 11.5]) == []


def test_a_calibrated_stop_holds_when_the_estimate_reads_low() -> None:
    # the true force 0.025 N/µs × travel, the estimate reading half of it: the
    # calibrated assist never commands past 11.75 N; on the estimate alone the same
    # low reading carries the true force past the ceiling
    def true_n(pwm: int) -> float:
        return 0.025 * (pwm - 1100)

    a = armed(CAL, pwm=1400)
    got = squeeze(a, 1400, lambda pwm: [0.5 * true_n(pwm)] * 2, turns=60)
    assert max(c.pwm_us for c in got) == CAL_STOP_US
    assert max(true_n(c.pwm_us) for c in got) <= 12.0 / 1.02
    b = armed(SERVO, pwm=1400)
    old = squeeze(b, 1400, lambda pwm: [0.5 * true_n(pwm)] * 2, turns=60)
    assert max(true_n(c.pwm_us) for c in old) > 12.0


def test_every_finger_far_above_the_ceiling_overrules_the_calibration() -> None:
    a = armed(CAL, pwm=1500)
    (c1,) = servo_cmds(a.step(1.0, *rows([SLIP, HOLD], [0.0, 0.9], fz=[10.0, 10.0])))
    assert c1.pwm_us == 1525
    # one finger reading far above (its fz moving with the shear): squeezes on
    (c2,) = servo_cmds(a.step(1.2, *rows([SLIP, HOLD], [0.0, 0.9], fz=[13.6, 11.0])))
    assert c2.pwm_us == 1550
    # every finger above the ceiling (12 N) while 11.25 N is commanded: the
    # calibration is wrong; the estimate's rule: back off a step at a time, never past
    # the takeover
    (c3,) = servo_cmds(a.step(1.4, *rows([SLIP, HOLD], [0.0, 0.9], fz=[13.6, 12.1])))
    assert c3.pwm_us == 1525 and "back off" in c3.reason
    (c4,) = servo_cmds(a.step(1.6, *rows([SLIP, HOLD], [0.0, 0.9], fz=[12.5, 12.4])))
    assert c4.pwm_us == 1500
    assert servo_cmds(a.step(1.8, *rows([SLIP, HOLD], [0.0, 0.9], fz=[12.5, 12.4]))) == []
    # and the estimate's stop for the rest of the grasp: at 11 N no squeeze
    assert servo_cmds(a.step(2.0, *rows([SLIP, HOLD], [0.0, 0.9], fz=[11.0, 11.0]))) == []
    # the next grasp trusts the calibration again
    a.step(2.2, *rows([GraspState.FREE] * 2, [np.nan] * 2))
    a.heartbeat(2.5)
    (c5,) = servo_cmds(a.step(2.6, *rows([SLIP, HOLD], [0.0, 0.9], fz=[11.0, 11.0])))
    assert c5.pwm_us == 1525
