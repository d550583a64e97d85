"""The monitor's Zenoh session, opened in the background and retried until it works.

A top-side monitor is often started before the vehicle (or its tether) is up: a client
session cannot open without its router. :class:`ZenohLink` validates the settings at
once (a bad config is a user error, reported before anything starts), then keeps trying
to open the session every ``retry_s`` while the dashboard already serves the page (which
says so). Once open, Zenoh itself reconnects after a cut link.

:meth:`ZenohLink.close` is bounded: the undeclaration and the session's close run in a
daemon thread (started early by :meth:`ZenohLink.begin_close`) waited for at most
``timeout_s`` (Zenoh's own close may wait seconds for its tasks, behind callbacks in
flight, on a loaded machine under a flood).
"""

from __future__ import annotations

import logging
import threading
from typing import Any

from seaskin_gateway.zenoh_conf import ZenohSettings

from .bridge import CommandResult, Subscription, send_command, subscribe
from .hub import Hub
from .session import open_retrying

log = logging.getLogger(__name__)

CLOSE_S = 2.0  # the longest close() waits for Zenoh


class ZenohLink:
    def __init__(self, settings: ZenohSettings, hub: Hub, retry_s: float = 2.0) -> None:
        settings.to_config()  # raises ConfigError now for a bad file or value
        self.settings = settings
        self.hub = hub
        self.retry_s = retry_s
        self._session: Any = None
        self._subscription: Subscription | None = None
        self._state = f"connecting ({settings.describe()})"
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._closing_lock = threading.Lock()
        self._closer: threading.Thread | None = None
        self._thread = threading.Thread(target=self._connect, name="zenoh-link", daemon=True)

    def start(self) -> ZenohLink:
        self._thread.start()
        return self

    def _connect(self) -> None:
        opened = open_retrying(self.settings, self._stop, self.retry_s, self._waiting)
        if opened is None:
            return
        session, attempts = opened
        with self._lock:
            if self._stop.is_set():
                session.close()
                return
            self._session = session
            self._subscription = subscribe(session, self.hub)
            self._state = "connected"
        log.info("zenoh: connected (%s) after %d attempt(s)", self.settings.describe(),
                 attempts)

    def _waiting(self, state: str) -> None:
        self._state = state

    @property
    def state(self) -> str:
        """'connected', or 'connecting (…)' with the last reason."""
        return self._state

    def wait_connected(self, timeout_s: float) -> bool:
        self._thread.join(timeout_s)
        return self._session is not None

    def command(self, vehicle: str, finger: str | None, command: str) -> CommandResult:
        session = self._session
        if session is None:
            return CommandResult(vehicle, finger, command, "error",
                                 f"not connected to Zenoh: {self._state}")
        return send_command(session, vehicle, finger, command)

    def begin_close(self) -> None:
        """Stop connecting and start undeclaring and closing the session in a daemon
        thread (once); returns at once, so an event loop may call it."""
        with self._closing_lock:
            if self._closer is None:
                self._stop.set()
                self._closer = threading.Thread(target=self._close_session,
                                                name="zenoh-close", daemon=True)
                self._closer.start()

    def close(self, timeout_s: float = CLOSE_S) -> bool:
        """:meth:`begin_close`, then wait for it at most ``timeout_s``: True if the
        session closed, else False (logged) and Zenoh goes on closing in the background.
        A connection still being opened closes itself when it opens (``_connect``)."""
        self.begin_close()
        assert self._closer is not None
        self._closer.join(timeout_s)
        if self._closer.is_alive():
            log.warning("zenoh: the session did not close within %g s; not waiting",
                        timeout_s)
            return False
        return True

    def _close_session(self) -> None:
        with self._lock:
            subscription, self._subscription = self._subscription, None
            session, self._session = self._session, None
            if subscription is not None:
                subscription.undeclare()
            if session is not None:
                session.close()
