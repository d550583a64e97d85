"""The live gateway: a python-can bus in, the pure pipeline, the sinks out.

One loop in one thread owns the bus and the pipeline. Commands (Zenoh queryable,
MAVLink COMMAND_LONG) enter through :meth:`GatewayService.handle_command`, which takes
the same lock, so a tare never lands in the middle of a batch. Frames to the skins
(SKIN_CMD) are queued and sent by the loop.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .core import schema
from .core.alarms import AlarmEdges
from .core.command import CommandRequest, CommandValidator, Refusal
from .core.flags import BIT, names
from .core.framebatch import FrameBatch, RawFrame
from .core.types import Command, Flag, SkinError
from .engine import Engine
from .sinks.base import Alarm, Sink
from .sinks.logtap import LogTap
from .sinks.records import grip_mu

if TYPE_CHECKING:
    from .blueos.vehicle import VehicleDepth

log = logging.getLogger(__name__)
_SMALL_TURN = 256  # frames: up to this many, assembled one by one rather than in numpy
# (measured: 72 frames cost 280 µs one by one and 830 µs in numpy, 288 frames 1,100 / 880)
_SEVERITY = {"overload": 4, "sensor_fault": 4, "taxel_stuck": 4, "taxel_drift": 5,
             "slip": 5}  # MAV_SEVERITY_WARNING/NOTICE
_MIN_STATUS_GAP_S = 0.1  # "on change" status messages at most this often
_STALE_BIT = BIT[Flag.STALE]
_NO_MODEL_BIT = BIT[Flag.NO_MODEL]
_PERIODIC_S = 0.005  # health/status/heartbeat checks and MAVLink commands: this often at
# most (live turns come 250–1,000 times a second; the checks cost ~35 µs); SKIN_CMDs at once
_IDLE_S = 0.02  # with no frame for this long, the loop does its periodic work anyway


def _percentiles_ms(seconds: list[float]) -> dict[str, float]:
    """p50, p99, max (ms) and n of the last 20,000 values; {} when there are none."""
    x = np.asarray(seconds[-20000:]) * 1000.0
    if x.size == 0:
        return {}
    return {"p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99)),
            "max": float(x.max()), "n": float(x.size)}


def finger_statuses(engine: Engine, now_bus: float, rates: dict[str, float],
                    ) -> list[dict[str, Any]]:
    """Every finger's status payload at bus time ``now_bus`` (live and in a replay)."""
    pipe = engine.pipeline
    out = []
    for f in pipe.fingers:
        st = f.status
        skin = None if st is None else {
            "uptime_ms": st.uptime_ms, "sample_rate_hz": st.sample_rate_hz,
            "fw_version": st.fw_version,
            "errors": [str(e.name).lower() for e in SkinError if e and st.errors & e]}
        state = f.baseline.state
        if state == "settled" and pipe.depth.transient_now(now_bus):
            state = "settling"
        out.append(schema.status_payload(
            vehicle=engine.cfg.vehicle, finger=f.cfg.name, node=f.cfg.node,
            contact=f.baseline.contact, baseline=state,
            flags=names(pipe.current_flags(f, now_bus)), skin=skin,
            rate_hz=rates.get(f.cfg.name, 0.0)))
    return out


class GatewayService:
    def __init__(self, engine: Engine, bus: Any, sinks: Sequence[Sink]) -> None:
        self.engine = engine
        self.cfg = engine.cfg
        self.bus = bus
        self.sinks = list(sinks)
        self.lock = threading.RLock()
        self.alarms = AlarmEdges({f.node: f.name for f in self.cfg.fingers},
                                 [f.name for f in self.cfg.fingers])
        self.started = time.monotonic()
        self._outbox: deque[tuple[int, bytes]] = deque()
        self._latency: list[float] = []
        self._bus_lag: list[float] = []  # per turn: wall clock − the newest frame's bus time
        self._turns: list[tuple[int, float, float, bool]] = []  # frames, delay, cost, busy
        self._period_samples: dict[int, int] = {}
        self._period_frames = 0
        self._period_turns = 0  # process() calls: the live path's cost follows these
        self._last_period = time.monotonic()
        self._rates: dict[str, float] = {}
        self._next_health = 0.0
        self._next_status = 0.0
        self._last_status_sent = 0.0
        self._status_sig: tuple[Any, ...] = ()
        self._bus_offset = 0.0  # bus clock − wall clock, from the latest frame
        self.published = 0
        self.send_errors = 0
        self.validator = CommandValidator([f.name for f in self.cfg.fingers])
        self.commands_refused = 0  # requests that did not validate
        self.command_errors = 0  # commands (or a sink's poll) that failed inside
        self.logtap = LogTap.attach(logging.getLogger("seaskin_gateway"))
        self.vehicle: VehicleDepth | None = None  # [depth] source vehicle/auto (BlueOS)
        self.assist: Any = None  # the grip assist (.assist.AssistLink) with [grip] assist

    # -- the loop -----------------------------------------------------------------------
    def run(self, stop: threading.Event, duration_s: float | None = None) -> None:
        """Turns until ``stop``: frames from the intake (read in as few calls as the
        interface allows), coalesced as :mod:`.coalesce` decides within ``[bus]
        max_coalesce_ms``, processed; then the periodic work (at most every 5 ms, and
        whenever a frame to the skins is waiting)."""
        from .coalesce import Coalescer, missing_parts
        from .intake import IntakeKind, open_intake

        end = None if not duration_s else time.monotonic() + duration_s
        kind: IntakeKind = "recv" if self.cfg.bus.intake == "recv" else "auto"
        intake = open_intake(self.bus, kind=kind)
        # python-can Messages only when a sink keeps the frames (the dive log)
        messages = any(s.wants_frames for s in self.sinks)
        drain = intake.drain if messages else intake.drain_raw
        process = self.process if messages else self.process_raw
        frame_id: Callable[[Any], int] = ((lambda m: m.arbitration_id) if messages
                                          else (lambda f: f[1]))
        coalescer = Coalescer(drain, self.cfg.bus.max_coalesce_ms / 1000.0,
                              missing_parts(self.engine.icd.taxel, frame_id))
        log.info("bus intake: %s (%s), coalescing up to %g ms", intake.name,
                 "messages" if messages else "raw frames", self.cfg.bus.max_coalesce_ms)
        next_periodic = 0.0
        clock = time.perf_counter
        for node in self.engine.models.awaited_nodes():  # who are you? (SKIN_ID answers)
            self._outbox.append(self.engine.icd.encode_cmd(node, Command.REQUEST_STATUS))
        try:
            while not stop.is_set() and (end is None or time.monotonic() < end):
                frames = coalescer.take(_IDLE_S)
                with self.lock:
                    if frames:
                        t0 = clock()
                        process(frames)
                        cost = clock() - t0
                        coalescer.done(cost)
                        self._turns.append((len(frames), coalescer.delay_s, cost,
                                            coalescer.busy))
                    now = time.monotonic()
                    if now >= next_periodic or self._outbox:
                        self.periodic(now)
                        next_periodic = now + _PERIODIC_S
        finally:
            intake.close()

    def process(self, msgs: Sequence[Any]) -> None:
        """One turn's python-can Messages (non-empty): given to the sinks that want
        frames, assembled, and the completed samples processed and published."""
        eng = self.engine
        for s in self.sinks:
            if s.wants_frames:
                s.on_frames(msgs)
        if len(msgs) <= _SMALL_TURN:  # frame by frame in plain integers: cheaper for a few
            push = eng.assembler.push_message
            for m in msgs:
                push(m)
        else:
            eng.assembler.push_batch(FrameBatch.from_messages(msgs), eng.decoder)
        self._assembled(len(msgs), float(msgs[-1].timestamp))

    def process_raw(self, frames: Sequence[RawFrame]) -> None:
        """:meth:`process` for :data:`RawFrame` tuples (no sink wants frames)."""
        eng = self.engine
        if len(frames) <= _SMALL_TURN:
            eng.assembler.push_frames(frames)
        else:
            eng.assembler.push_batch(FrameBatch.from_raw(frames), eng.decoder)
        self._assembled(len(frames), frames[-1][0])

    def _assembled(self, n_frames: int, last_t: float) -> None:
        eng = self.engine
        self._period_frames += n_frames
        self._period_turns += 1
        self._bus_offset = last_t - time.time()
        self._bus_lag.append(-self._bus_offset)
        statuses = eng.assembler.take_status()
        if statuses:
            eng.pipeline.push_status(statuses)
        depth = eng.assembler.take_depth()
        if self.vehicle is not None:  # BlueOS: the vehicle's depth where [depth] says
            depth = self.vehicle.merge(depth, self._bus_offset)
        if depth:
            eng.pipeline.push_depth(depth)
            for s in self.sinks:
                s.on_depth(depth)
        eng.take_serials()  # a skin's serial first: its samples get its model
        samples = eng.assembler.take_arrays(by_node=True)
        if len(samples) == 0:
            return
        batch = eng.pipeline.process(samples)
        grip_events = eng.pipeline.grip_events
        if batch.grip is not None:  # the call's grip events and μ, before its batch
            mu = grip_mu(eng.pipeline.grip, len(eng.pipeline.fingers))
            for s in self.sinks:
                s.on_grip(grip_events, mu)
        for s in self.sinks:
            s.on_wrenches(batch)
        if self.assist is not None:
            self.assist.on_batch(batch, eng.pipeline.grip_events)
        self.published += len(batch)
        now = time.time() + self._bus_offset
        self._latency.extend((now - batch.t).tolist())
        for node in batch.node.tolist():
            self._period_samples[node] = self._period_samples.get(node, 0) + 1
        alarms = self.alarms.update(batch, grip_events)
        if (batch.flags & _NO_MODEL_BIT).any():
            alarms += eng.models.alarms(batch)
        for kind, finger, text in alarms:
            log.warning("alarm: %s", text)
            alarm = Alarm(kind, finger, text, _SEVERITY.get(kind, 4))
            for s in self.sinks:
                s.on_alarm(alarm)

    def periodic(self, now: float) -> None:
        if self.vehicle is not None:  # the vehicle's depth also while no frame comes
            depth = self.vehicle.merge((), self._bus_offset)
            if depth:
                self.engine.pipeline.push_depth(depth)
                for s in self.sinks:
                    s.on_depth(depth)
        while self._outbox:
            fid, data = self._outbox.popleft()
            self._send(fid, data)
        for record in self.logtap.take():
            for s in self.sinks:
                s.on_log(record)
        if now >= self._next_health:
            self._update_rates(now)
            h = self.health()
            for s in self.sinks:
                s.on_health(h)
            self._next_health = now + self.cfg.zenoh.health_period_s
        sig = self._status_signature()
        if now >= self._next_status or (sig != self._status_sig and now - self._last_status_sent
                                        >= _MIN_STATUS_GAP_S):
            self._status_sig = sig
            statuses = self.statuses()
            for s in self.sinks:
                s.on_status(statuses)
            self._next_status = now + self.cfg.zenoh.status_period_s
            self._last_status_sent = now
        for s in self.sinks:
            try:  # incoming commands are handled here: one that fails must not stop the loop
                s.poll(now)
            except Exception:
                self.command_errors += 1
                log.exception("%s: poll failed", s.name)
        if self.assist is not None:
            self.assist.tick()

    def _status_signature(self) -> tuple[Any, ...]:
        """What makes a status change worth sending at once (cheap: no payloads)."""
        return tuple((f.baseline.contact, f.baseline.state, f.last_flags & ~_STALE_BIT)
                     for f in self.engine.pipeline.fingers)

    def _send(self, fid: int, data: bytes) -> None:
        """A frame to the skins (SKIN_CMD); once sent, also to the sinks that keep frames
        (the dive log's CAN log holds what the gateway said as well as what it heard)."""
        import can

        msg = can.Message(arbitration_id=fid, data=data, is_extended_id=False, is_rx=False,
                          timestamp=time.time() + self._bus_offset)
        try:
            self.bus.send(msg)
        except can.CanError as exc:
            self.send_errors += 1
            log.warning("cannot send 0x%03X: %s", fid, exc)
            return
        for s in self.sinks:
            if s.wants_frames:
                s.on_frames([msg])

    # -- state for health and status ----------------------------------------------------
    def _update_rates(self, now: float) -> None:
        dt = now - self._last_period
        if dt <= 0:
            return
        rates = {"frames": self._period_frames / dt, "turns": self._period_turns / dt}
        total = 0
        for f in self.cfg.fingers:
            n = self._period_samples.get(f.node, 0)
            rates[f.name] = n / dt
            total += n
        rates["samples"] = total / dt
        self._rates = rates
        self._period_frames = 0
        self._period_turns = 0
        self._period_samples = {}
        self._last_period = now

    def _latency_ms(self) -> dict[str, float]:
        out = _percentiles_ms(self._latency)
        self._latency = []
        return out

    def _bus_lag_ms(self) -> dict[str, float]:
        out = _percentiles_ms(self._bus_lag)
        self._bus_lag = []
        return out

    def _turn_figures(self) -> dict[str, float]:
        """The last period's turns: turns/s, frames per turn, how long a turn waited for
        frames to gather (p50, p99, max), its wall time (p50, p99), the share of turns that
        found a backlog (``busy``)."""
        turns, self._turns = self._turns[-20000:], []
        if not turns:
            return {}
        a = np.asarray(turns, dtype=float)
        a[:, 1:3] *= 1e3  # delay, cost: ms
        (f50, d50, c50), (f99, d99, c99) = np.percentile(a[:, :3], [50, 99], axis=0)
        return {"per_s": self._rates.get("turns", 0.0), "frames_p50": float(f50),
                "frames_p99": float(f99), "coalesce_ms_p50": float(d50),
                "coalesce_ms_p99": float(d99), "coalesce_ms_max": float(a[:, 1].max()),
                "cost_ms_p50": float(c50), "cost_ms_p99": float(c99),
                "busy": float(a[:, 3].mean()), "n": float(len(turns))}

    def counters(self) -> dict[str, int]:
        c = self.engine.assembler.counters().as_dict()
        c["unconfigured_samples"] = self.engine.pipeline.unconfigured
        c["published"] = self.published
        c["send_errors"] = self.send_errors
        c["commands_refused"] = self.commands_refused
        c["command_errors"] = self.command_errors
        c["log_dropped"] = self.logtap.dropped
        for s in self.sinks:
            c.update(s.counters())
        if self.vehicle is not None:
            c.update(self.vehicle.counters())
        if self.assist is not None:
            c.update(self.assist.counters())
        return c

    def health(self) -> dict[str, Any]:
        return schema.health_payload(
            vehicle=self.cfg.vehicle, uptime_s=time.monotonic() - self.started,
            counters=self.counters(), rates_hz=self._rates, latency_ms=self._latency_ms(),
            bus_lag_ms=self._bus_lag_ms(), turns=self._turn_figures(),
            model=self.engine.models.health(),
            alarms=[*self.alarms.current(), *self.engine.models.current_alarms()],
            assist=None if self.assist is None else self.assist.status())

    def statuses(self) -> list[dict[str, Any]]:
        return finger_statuses(self.engine, time.time() + self._bus_offset, self._rates)

    # -- commands -----------------------------------------------------------------------
    def handle_command(self, req: CommandRequest | Refusal | Mapping[str, Any]) -> dict[str, Any]:
        """A command → its ``command_reply`` (thread-safe). Zenoh and MAVLink hand in what
        :mod:`core.command` made of a request (a :class:`CommandRequest`, or the
        :class:`Refusal` of one that did not validate); a mapping is validated here. Only
        a validated request acts; one that fails inside answers ``internal`` and is
        counted (``command_errors``), and the gateway carries on."""
        if isinstance(req, Mapping):
            try:
                req = self.validator.from_mapping(req)
            except Refusal as exc:
                req = exc
        if isinstance(req, Refusal):
            self.commands_refused += 1
            log.warning("command refused (%s): %s", req.code, req.reason)
            return schema.command_reply(ok=False, result="error", code=req.code,
                                        reason=req.reason)
        try:
            with self.lock:
                return self._execute(req)
        except Exception as exc:
            self.command_errors += 1
            log.exception("command %s failed", req.command)
            return schema.command_reply(ok=False, result="error", code="internal",
                                        reason=f"{req.command} failed inside the gateway: "
                                               f"{type(exc).__name__}")

    def _execute(self, req: CommandRequest) -> dict[str, Any]:
        if req.command == "tare":
            return self._tare(req.finger)
        if req.command == "status":
            return schema.command_reply(ok=True, result="applied", health=self.health(),
                                        status=self.statuses())
        if req.command == "set_rate":
            code, arg = Command.SET_SAMPLE_RATE, req.arg("rate_hz")
        else:
            code = Command.START_STREAMING if req.command == "start" else Command.STOP_STREAMING
            arg = 0
        nodes = [f.node for f in self.cfg.fingers if req.finger in (None, f.name)]
        for node in nodes:
            self._outbox.append(self.engine.icd.encode_cmd(node, code, arg))
        return schema.command_reply(ok=True, result="applied",
                                    reason=f"{code.name} sent to nodes {nodes}")

    def _tare(self, finger: str | None) -> dict[str, Any]:
        results = self.engine.pipeline.tare(finger)
        ok = all(r.applied for r in results.values())
        reason = "; ".join(f"{name}: {r.reason}" for name, r in results.items()
                           if not r.applied)
        detail = {name: {"applied": r.applied, "reason": r.reason,
                         "baseline_v": list(r.baseline_v)} for name, r in results.items()}
        if ok:
            log.info("tare applied: %s", ", ".join(results))
        else:
            log.warning("tare refused: %s", reason)
        return schema.command_reply(ok=ok, result="applied" if ok else "refused",
                                    reason=reason, fingers=detail)

    def close(self) -> None:
        """Stop: samples still incomplete are given up and counted as dropped (so the
        final counters account for every frame), then every sink is closed (flushed)."""
        with self.lock:
            pending = self.engine.assembler.pending()
            self.engine.assembler.flush()
        if pending:
            log.info("stopping: %d incomplete samples counted as dropped", pending)
        self.logtap.detach()
        if self.vehicle is not None:
            self.vehicle.close()
        for s in self.sinks:
            try:
                s.close()
            except Exception:
                log.exception("closing %s", s.name)


