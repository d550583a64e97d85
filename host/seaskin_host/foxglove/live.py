"""The live Foxglove server: every seaskin Zenoh sample to a Foxglove WebSocket channel.

A Zenoh client of the router (like the dashboard) subscribes to ``seaskin/**``; each
sample's key names its channel (``core.channels.channel_for_key``: the key with a
leading ``/``, JSON, the payload's JSON Schema; the gateway log as ``foxglove.Log``), the
same channels the dive log's MCAP has. The wrench also goes as arrows
(``foxglove.SceneUpdate``, one per finger in the finger's frame, :data:`SCENE_HZ` per
vehicle) with the finger frames (``foxglove.FrameTransforms``, every second).

Every payload is checked before it goes out: wrench, taxels and grip first by
:mod:`.fastdecode` (msgspec: parsed and checked in one C pass; it only accepts), the rest
and whatever it refuses by the exact path: strict JSON (the hub's ``strict_loads``: no
``NaN``, no integer beyond 2**53, at most 256 brackets), valid
against its topic's schema (:mod:`.fastcheck`, generated from the same schemas; the
reason for a refusal from the dashboard's ``topside.checks``), its
``vehicle``/``finger`` those of its key; refused ones are counted, never forwarded. The
payload bytes themselves are forwarded unchanged (no re-encoding). Nothing is parsed
for a channel no client subscribes to (Foxglove's ``has_sinks``), except the wrenches
the arrows need while someone watches them. At most :data:`MAX_CHANNELS` channels
(keys from a hostile publisher are counted, not advertised).

Message times are the sample's bus time (``t``) where the payload has one, else the
wall clock: as in the dive log.

Samples come off Zenoh's FIFO in batches (:class:`ZenohFeed`: what is there, then
:data:`GATHER_S` for the rest: two of the gateway's bursts) and a batch is checked whole
before what passed is logged back to back (:meth:`FoxgloveBridge.ingest_many`): the drain
thread and the SDK's sender then wake once per batch, not per message — most of what a
message cost. Each key received is declared to Zenoh (:meth:`ZenohFeed._declare`): its
samples then come by id and are routed by the session's cached route.
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import orjson
from seaskin_gateway.core import channels, schema
from seaskin_gateway.core.errors import ConfigError
from seaskin_gateway.zenoh_conf import ZenohSettings

from ..topside.checks import CHECKS, strict_loads
from ..topside.session import open_retrying
from .fastcheck import FAST_CHECKS, compile_fast
from .fastdecode import DecodeError, decoder_for

log = logging.getLogger(__name__)

MAX_CHANNELS = 1024
MAX_PAYLOAD_BYTES = 16 * 1024
SCENE_HZ = channels.SCENE_HZ
SAMPLE_TOPICS = frozenset({"wrench", "taxels", "grip"})  # every sample: the bulk of the load
RETRY_S = 2.0
FIFO_SAMPLES = 16384  # Zenoh's queue in front of the bridge (a few seconds of a vehicle)
BATCH_MAX = 256  # samples taken off the FIFO at once, checked, then logged together
# Zenoh's receive runtime with one thread, not two (its default): the server's one link
# to the router needs no more, and two cost 2-3 points of a core more at 3 x 500 Hz
# (bench-foxglove, A/B twice under load 4-5: 13.5 % and 13.5 % against 16.8 and 15.5).
ZENOH_RUNTIME = "(rx: (worker_threads: 1))"
# a message time is a uint64 of ns: a valid payload's t (any number) beyond it, or not
# positive, is no bus time (the wall clock instead; int(inf) would fail the whole batch)
MAX_TIME_S = 1.8e10
# foxglove-sdk's tokio runtime with one worker, not one per core (its default): one
# thread sends to the clients; two woke each other per batch (set before the server
# starts: the SDK makes its runtime then; TOKIO_WORKER_THREADS is tokio's own variable)
SDK_WORKER_THREADS = "1"
# after the first sample of a burst, let the rest gather before the batch is taken: 15 ms
# takes two of the gateway's 10 ms bursts at once, so the drain thread and the SDK's
# sender wake 50 times a second, not 100 (the SDK's per-batch cost is most of its CPU:
# in-process, 4,500 messages/s in batches of 45 every 10 ms cost its runtime 2.1-2.9 %
# of a core, in batches of 90 every 20 ms 1.1-1.6 %); a sample reaches Foxglove up to
# ~16 ms later, about one frame of a 60 Hz display
GATHER_S = 0.015


_NAME_OK = compile_fast(schema.PAYLOAD_SCHEMAS["wrench"]["properties"]["vehicle"])


def _never(payload: Any) -> bool:
    """The check of a key whose vehicle or finger is not a valid name: nothing passes."""
    return False


@dataclass
class _Finger:
    vehicle: str
    finger: str
    latest: dict[str, Any] | None = None  # the latest wrench, checked and parsed
    raw: bytes | None = None  # or, unchecked, its bytes (parsed at the next tick)
    fresh: bool = False

    def wrench(self) -> dict[str, Any] | None:
        """The latest wrench (an unchecked one parsed and checked now, at most once)."""
        if self.latest is None and self.raw is not None:
            raw, self.raw = self.raw, None
            try:
                p = orjson.loads(raw)
            except orjson.JSONDecodeError:
                return None
            if (isinstance(p, dict) and FAST_CHECKS["wrench"](p)
                    and p.get("finger") == self.finger):
                self.latest = p
        return self.latest

    @property
    def frame_id(self) -> str:
        w = self.wrench()
        return str((w or {}).get("frame_id") or f"{self.finger}_skin")


@dataclass(slots=True)
class _Route:
    """What a key's samples need, found once per key."""

    base: Any  # the channel's foxglove BaseChannel
    vehicle: str
    finger: str | None
    topic: str
    check: Callable[[Any], bool]  # the generated schema check (fastcheck)
    sample: bool  # wrench, taxels or grip: every sample
    wrench: bool  # a finger's wrench: kept for its arrows
    fast: Callable[[bytes], Any] | None = None  # msgspec's decode (.fastdecode), or None
    post: Callable[[Any], bool] | None = None  # what the decode leaves to Python
    finger_state: _Finger | None = None  # made with the first wrench that goes out


class FoxgloveBridge:
    """Zenoh samples → Foxglove channels of one ``foxglove.Context``."""

    def __init__(self, context: Any, *, scene_hz: float = SCENE_HZ,
                 check_samples: bool = True) -> None:
        self.context = context
        self.scene_hz = scene_hz
        self.check_samples = check_samples
        self.forwarded = 0
        self.unwatched = 0
        self._channels: dict[str, Any] = {}  # topic → foxglove.Channel
        self._routes: dict[str, _Route] = {}
        self._scene_ch: dict[str, Any] = {}  # vehicle → its arrows' channel
        self._fingers: dict[tuple[str, str], _Finger] = {}
        self._lock = threading.Lock()
        self.counts: Counter[str] = Counter()
        self.refused_by_topic: Counter[str] = Counter()
        self.last_refusal = ""
        self._closed = False

    # -- channels -----------------------------------------------------------------------
    def channel(self, spec: channels.ChannelSpec) -> Any:
        ch = self._channels.get(spec.topic)
        if ch is None:
            import foxglove

            with self._lock:
                ch = self._channels.get(spec.topic)
                if ch is None:
                    if len(self._channels) >= MAX_CHANNELS:
                        return None
                    ch = foxglove.Channel(spec.topic, message_encoding=spec.message_encoding,
                                          schema=foxglove.Schema(
                                              name=spec.schema_name,
                                              encoding=spec.schema_encoding,
                                              data=spec.schema_data),
                                          context=self.context)
                    self._channels[spec.topic] = ch
        return ch

    def topics(self) -> list[str]:
        return sorted(self._channels)

    def _route(self, key: str) -> _Route | None:
        """A key's route, kept (at most MAX_CHANNELS)."""
        spec = channels.channel_for_key(key)
        parsed = schema.parse_key(key)
        if spec is None or parsed is None:
            self.counts["foreign"] += 1
            return None
        ch = self.channel(spec)
        if ch is None:
            self.counts["channels_refused"] += 1
            return None
        vehicle, finger, topic = parsed
        names_ok = _NAME_OK(vehicle) and (finger is None or _NAME_OK(finger))
        route = _Route(ch.base, vehicle, finger, topic,
                       FAST_CHECKS[topic] if names_ok else _never,  # as the hub: refused
                       topic in SAMPLE_TOPICS, topic == "wrench" and finger is not None)
        dec = decoder_for(topic, vehicle, finger) if topic in SAMPLE_TOPICS else None
        if dec is not None:
            route.fast, route.post = dec.decode, dec.post
        self._routes[key] = route
        return route

    def _refuse(self, topic: str, reason: str) -> None:
        self.counts["refused"] += 1
        self.refused_by_topic[topic] += 1
        self.last_refusal = f"{topic}: {reason}"[:200]

    def _reason(self, r: _Route, payload: Any) -> str:
        """Why a payload the generated check said no to (or that names another vehicle or
        finger than its key) is refused: the dashboard's checks say what is wrong."""
        if r.check is _never:
            return f"a bad vehicle or finger name in the key ({r.vehicle!r}, {r.finger!r})"
        if type(payload) is not dict:
            return "not an object"
        err = None if r.check(payload) else (CHECKS[r.topic](payload) or "invalid")
        if err is None and payload.get("vehicle", r.vehicle) != r.vehicle:
            err = f"vehicle {payload.get('vehicle')!r} on {r.vehicle!r}'s key"
        if err is None and r.finger is not None and payload.get("finger") != r.finger:
            err = f"finger {payload.get('finger')!r} on {r.finger!r}'s key"
        return err or "invalid"

    # -- samples ------------------------------------------------------------------------
    def ingest(self, key: str, data: bytes, now: float | None = None) -> bool:
        """One Zenoh sample; True when it went out on its channel."""
        return self.ingest_many(((key, data),), now) == 1

    def ingest_many(self, samples: Iterable[tuple[str, bytes]],
                    now: float | None = None) -> int:
        """Zenoh samples (key, payload), in order: each checked, then those that pass
        logged together on their channels (in the same order); returns how many went
        out. ``now`` (seconds) stamps those without a bus time (default: the clock)."""
        if self._closed:
            return 0
        routes = self._routes
        check_samples = self.check_samples
        wall_ns = time.time_ns() if now is None else int(now * 1e9)
        out: list[tuple[Any, bytes, int]] = []
        put = out.append
        for key, data in samples:
            r = routes.get(key)
            if r is None:
                r = self._route(key)
                if r is None:
                    continue
            base = r.base
            if not base.has_sinks() and not (r.wrench and self._scene_watched(r.vehicle)):
                self.unwatched += 1
                continue
            if len(data) > MAX_PAYLOAD_BYTES:
                self._refuse(r.topic, f"{len(data)} bytes")
                continue
            if r.sample and not check_samples:
                if r.wrench and (f := r.finger_state or self._wrench_finger(r)) is not None:
                    f.raw, f.latest, f.fresh = data, None, True
                put((base, data, wall_ns))
                continue
            if (fast := r.fast) is not None:  # parsed and checked in one pass, in C
                try:
                    m = fast(data)
                except DecodeError:  # not necessarily invalid: the exact path says
                    pass
                else:
                    if r.post is None or r.post(m):
                        t = m.t
                        if r.wrench and (f := r.finger_state
                                         or self._wrench_finger(r)) is not None:
                            f.raw, f.latest, f.fresh = data, None, True  # parsed if drawn
                        put((base, data, int(t * 1e9) if type(t) is float
                             and 0 < t < MAX_TIME_S else wall_ns))
                        continue
            try:  # the exact path: strict JSON (the hub's), then the schema
                p = strict_loads(data)
            except ValueError as exc:
                self._refuse(r.topic, f"not strict JSON: {str(exc)[:80]}")
                continue
            if not (type(p) is dict and r.check(p)
                    and p.get("vehicle", r.vehicle) == r.vehicle
                    and (r.finger is None or p.get("finger") == r.finger)):
                self._refuse(r.topic, self._reason(r, p))
                continue
            if r.topic == "log":  # the record's own time, as foxglove.Log
                ts = p["timestamp"]
                ns = int((ts["sec"] + ts["nsec"] / 1e9) * 1e9)
                if ns >= MAX_TIME_S * 1e9:
                    ns = wall_ns
                data = orjson.dumps(channels.log_message(p))
            elif type(t := p.get("t")) is float and 0 < t < MAX_TIME_S:  # the bus time
                ns = int(t * 1e9)
            else:
                ns = wall_ns
            if r.wrench and (f := r.finger_state or self._wrench_finger(r)) is not None:
                f.raw, f.latest, f.fresh = None, p, True
            put((base, data, ns))
        for base, data, ns in out:  # together: the server's sender wakes once for them
            base.log(data, ns, None)
        self.forwarded += len(out)
        return len(out)

    def _wrench_finger(self, r: _Route) -> _Finger | None:
        assert r.finger is not None
        r.finger_state = self._finger(r.vehicle, r.finger)
        return r.finger_state

    def _finger(self, vehicle: str, finger: str) -> _Finger | None:
        with self._lock:
            f = self._fingers.get((vehicle, finger))
            if f is None and len(self._fingers) < MAX_CHANNELS:
                f = self._fingers[vehicle, finger] = _Finger(vehicle, finger)
        return f

    def _scene_watched(self, vehicle: str) -> bool:
        ch = self._scene_ch.get(vehicle)
        return ch is None or ch.has_sinks()  # not yet made: made at the next tick

    # -- arrows and frames --------------------------------------------------------------
    def tick(self, now: float, send_tf: bool) -> int:
        """Publish each vehicle's arrows (fingers with a new wrench since the last tick)
        and, with ``send_tf``, its finger frames; returns how many messages went out."""
        by_vehicle: dict[str, list[_Finger]] = {}
        for f in list(self._fingers.values()):
            by_vehicle.setdefault(f.vehicle, []).append(f)
        sent = 0
        for vehicle, fingers in by_vehicle.items():
            fingers.sort(key=lambda f: f.finger)
            if send_tf:
                msg = channels.frame_transforms(vehicle, [f.frame_id for f in fingers], now)
                tf = self.channel(channels.tf_channel(vehicle))
                if tf is not None:
                    tf.log(orjson.dumps(msg), log_time=int(now * 1e9))
                    sent += 1
            fresh = [f for f in fingers if f.fresh]
            for f in fresh:
                f.fresh = False
            latest = [w for w in (f.wrench() for f in fresh) if w is not None]
            if not latest:
                continue
            sc = self._scene_ch.get(vehicle) or self.channel(channels.scene_channel(vehicle))
            if sc is not None:
                self._scene_ch[vehicle] = sc
                t = max(float(w["t"]) for w in latest)
                t = t if 0 < t < MAX_TIME_S else now
                sc.log(orjson.dumps(channels.scene_update(latest)), log_time=int(t * 1e9))
                sent += 1
        return sent

    def close(self) -> None:
        self._closed = True


class SceneTicker:
    """A thread calling :meth:`FoxgloveBridge.tick` ``scene_hz`` times a second."""

    def __init__(self, bridge: FoxgloveBridge, tf_period_s: float = channels.TF_PERIOD_S):
        self.bridge = bridge
        self.tf_period_s = tf_period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="foxglove-scene", daemon=True)

    def start(self) -> SceneTicker:
        self._thread.start()
        return self

    def _run(self) -> None:
        dt = 1.0 / self.bridge.scene_hz
        next_tf = 0.0
        while not self._stop.wait(dt):
            now = time.time()
            send_tf = now >= next_tf
            if send_tf:
                next_tf = now + self.tf_period_s
            try:
                self.bridge.tick(now, send_tf)
            except Exception:  # never end the ticker on one bad message
                log.exception("foxglove: scene tick failed")

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)


class ZenohFeed:
    """A Zenoh session (opened in the background, retried every ``retry_s`` until the
    router answers) whose ``seaskin/**`` samples go to ``ingest`` in batches of
    (key, payload), in the order they came."""

    def __init__(self, settings: ZenohSettings,
                 ingest: Callable[[list[tuple[str, bytes]]], Any],
                 retry_s: float = RETRY_S, gather_s: float = GATHER_S,
                 declare_max: int = MAX_CHANNELS) -> None:
        settings.to_config()  # a bad file or value is an error now, before anything starts
        self.settings = settings
        self.ingest = ingest
        self.retry_s = retry_s
        self.gather_s = gather_s
        self.declare_max = declare_max
        self.declared: dict[str, Any] = {}  # key → its declared zenoh.KeyExpr (or None)
        self.state = f"connecting ({settings.describe()})"
        self._session: Any = None
        self._subscriber: Any = None
        self._stop = threading.Event()
        self._connected = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._connect, name="zenoh-feed", daemon=True)

    def start(self) -> ZenohFeed:
        self._thread.start()
        return self

    def _connect(self) -> None:
        opened = open_retrying(self.settings, self._stop, self.retry_s, self._waiting)
        if opened is None:
            return
        session = opened[0]
        import zenoh

        with self._lock:
            if self._stop.is_set():
                session.close()
                return
            self._session = session
            self._subscriber = session.declare_subscriber(
                schema.all_vehicles(), zenoh.handlers.FifoChannel(FIFO_SAMPLES))
            self.state = "connected"
            self._connected.set()
        log.info("zenoh: connected (%s)", self.settings.describe())
        self._drain(self._subscriber)

    def _declare(self, key: str) -> None:
        """Declare a key the feed receives (at most ``declare_max``) as a key expression
        of this session: the router then sends its samples by the declaration's id, and
        the session routes them by its resource (its route computed once), not by the
        key's string parsed and matched against the subscription on every sample — half
        of Zenoh's receive thread at 3 x 500 Hz (bench-foxglove, side by side: 1.7-1.8 %
        of a core against 3.1-3.2). Keys beyond the cap (a hostile publisher's) are
        still received, by string."""
        if len(self.declared) >= self.declare_max:  # not kept: the dict stays bounded
            return
        try:
            self.declared[key] = self._session.declare_keyexpr(key)
        except Exception:  # the session closing: the samples still come (by string)
            self.declared[key] = None

    def _waiting(self, state: str) -> None:
        self.state = state

    def _drain(self, subscriber: Any) -> None:
        """Take the samples off Zenoh's FIFO (this thread, not Zenoh's: a slow moment
        here never stalls Zenoh's receive path) until the subscription ends: woken by a
        burst's first sample, wait GATHER_S for the rest of it, then hand over what is
        there as one batch (BATCH_MAX at most: then at once the next), and block again.
        On this project's VM a wake-up costs 20-50 us of CPU: one per burst, not one
        per sample."""
        ingest = self.ingest
        recv, try_recv = subscriber.recv, subscriber.try_recv
        stop, gather_s, sleep = self._stop, self.gather_s, time.sleep
        declared = self.declared
        while not stop.is_set():
            try:
                s = recv()  # idle: wait for the next burst
                if gather_s > 0:
                    sleep(gather_s)  # (not stop.wait: twice the CPU; a stop waits GATHER_S)
                while s is not None:
                    batch = [s]
                    while len(batch) < BATCH_MAX and (s := try_recv()) is not None:
                        batch.append(s)
                    try:
                        items = [(str(x.key_expr), x.payload.to_bytes()) for x in batch]
                        for key, _ in items:
                            if key not in declared:
                                self._declare(key)
                        ingest(items)
                    except Exception:
                        log.exception("foxglove: a batch of samples failed")
                    s = try_recv() if len(batch) == BATCH_MAX else None
            except Exception:  # the subscriber was undeclared: the end
                return

    def wait_connected(self, timeout_s: float) -> bool:
        """True once subscribed (the thread then drains: it is not waited for)."""
        return self._connected.wait(timeout_s)

    def close(self, timeout_s: float = 2.0) -> bool:
        """Undeclare and close in a daemon thread, waited for at most ``timeout_s``."""
        self._stop.set()

        def close() -> None:
            with self._lock:
                sub, self._subscriber = self._subscriber, None
                session, self._session = self._session, None
            if sub is not None:  # refused while the drain is blocked in recv() ("Already
                with contextlib.suppress(Exception):  # borrowed"): the close ends that recv
                    sub.undeclare()
            if session is not None:
                session.close()

        t = threading.Thread(target=close, name="zenoh-close", daemon=True)
        t.start()
        t.join(timeout_s)
        return not t.is_alive()


def app_url(ws_url: str) -> str:
    """The Foxglove web app's link that opens ``ws_url`` as a data source."""
    from urllib.parse import quote

    return ("https://app.foxglove.dev/?ds=foxglove-websocket&ds.url="
            + quote(ws_url, safe=""))


@dataclass
class LiveServer:
    """The running pieces: the Foxglove server, the bridge, the scene ticker, the feed."""

    server: Any
    bridge: FoxgloveBridge
    ticker: SceneTicker
    feed: ZenohFeed
    host: str

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.server.port}"

    def stop(self) -> None:
        self.bridge.close()
        self.ticker.stop()
        self.feed.close()
        self.server.stop()


def one_rx_thread() -> None:
    """Zenoh's receive runtime of this process with :data:`ZENOH_RUNTIME`, and
    foxglove-sdk's with :data:`SDK_WORKER_THREADS` workers (unless the environment says
    otherwise): read when the first session opens and when the server starts, so call
    this before either."""
    os.environ.setdefault("ZENOH_RUNTIME", ZENOH_RUNTIME)
    os.environ.setdefault("TOKIO_WORKER_THREADS", SDK_WORKER_THREADS)


def start_live(settings: ZenohSettings, host: str = "127.0.0.1", port: int = 8765,
               scene_hz: float = SCENE_HZ, *, check_samples: bool = True) -> LiveServer:
    """Start the Foxglove server on ``host:port`` (0: any free port), then the Zenoh
    feed; ConfigError for a bad Zenoh config or a port that cannot be bound."""
    import foxglove

    feed_settings = settings
    feed_settings.to_config()
    one_rx_thread()  # before the SDK's runtime starts (with the server)
    context = foxglove.Context()
    try:
        server = foxglove.start_server(name="seaskin", host=host, port=port,
                                       context=context)
    except Exception as exc:  # the SDK raises a RuntimeError-like error on bind
        raise ConfigError(None, "--host/--port", f"cannot serve on {host}:{port}: "
                                                 f"{exc}") from None
    bridge = FoxgloveBridge(context, scene_hz=scene_hz, check_samples=check_samples)
    ticker = SceneTicker(bridge).start()
    feed = ZenohFeed(feed_settings, bridge.ingest_many).start()
    return LiveServer(server, bridge, ticker, feed, host)
