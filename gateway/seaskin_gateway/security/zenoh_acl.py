"""Zenoh with mutual TLS and access control: the router's config and each role's.

Identities are certificate common names (see :mod:`.pki`):

=========  ==============================================================
gateway    publishes ``seaskin/**``, serves the command queryable
topside    subscribes to ``seaskin/**`` (dashboards, watch, loggers); never publishes
operator   as topside, and may query ``seaskin/*/gateway/command``
=========  ==============================================================

The router denies by default; a session without a certificate from our CA cannot even
open (mutual TLS), and a topside session's command queries never reach the gateway.
Every config here has multicast scouting off and explicit endpoints. The files are
plain JSON, which is valid JSON5 for ``zenoh.Config.from_file`` / ``--zenoh FILE``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..core.schema import ROOT

ROLES = ("gateway", "topside", "operator")
ALL_MESSAGES = ["put", "delete", "declare_subscriber", "declare_queryable", "query", "reply",
                "liveliness_token", "liveliness_query", "declare_liveliness_subscriber"]


def command_keys() -> list[str]:
    return [f"{ROOT}/*/gateway/command"]


def access_control() -> dict[str, Any]:
    """The router's ``access_control`` section."""
    everything = [f"{ROOT}/**"]
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": [
            {"id": "publish-telemetry", "permission": "allow", "flows": ["ingress", "egress"],
             "messages": ALL_MESSAGES, "key_exprs": everything},
            # watchers declare subscribers (towards the router) and receive samples
            # (from it); they can never publish into seaskin/**
            {"id": "subscribe-telemetry", "permission": "allow", "flows": ["ingress"],
             "messages": ["declare_subscriber"], "key_exprs": everything},
            {"id": "receive-telemetry", "permission": "allow", "flows": ["egress"],
             "messages": ["put", "delete"], "key_exprs": everything},
            # the operator's queries go in, the gateway's replies come back out
            {"id": "send-commands", "permission": "allow", "flows": ["ingress"],
             "messages": ["query"], "key_exprs": command_keys()},
            {"id": "receive-replies", "permission": "allow", "flows": ["egress"],
             "messages": ["reply"], "key_exprs": command_keys()},
        ],
        "subjects": [{"id": role, "cert_common_names": [role]} for role in ROLES],
        "policies": [
            {"id": "gateway", "rules": ["publish-telemetry"], "subjects": ["gateway"]},
            {"id": "watchers", "rules": ["subscribe-telemetry", "receive-telemetry"],
             "subjects": ["topside", "operator"]},
            {"id": "operator", "rules": ["send-commands", "receive-replies"],
             "subjects": ["operator"]},
        ],
    }


def _tls(folder: Path, name: str, *, listen: bool) -> dict[str, Any]:
    t: dict[str, Any] = {
        "root_ca_certificate": str(folder / "ca.crt"),
        "enable_mtls": True,
        "verify_name_on_connect": True,
        "connect_private_key": str(folder / f"{name}.key"),
        "connect_certificate": str(folder / f"{name}.crt"),
    }
    if listen:
        t["listen_private_key"] = str(folder / f"{name}.key")
        t["listen_certificate"] = str(folder / f"{name}.crt")
    return t


def router_config(folder: Path, listen: Sequence[str]) -> dict[str, Any]:
    """A router listening on ``listen`` (``tls/HOST:PORT``) with mTLS and the ACL."""
    return {
        "mode": "router",
        "listen": {"endpoints": list(listen)},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": {"link": {"tls": _tls(folder, "router", listen=True)}},
        "access_control": access_control(),
    }


def client_config(folder: Path, role: str, connect: Sequence[str]) -> dict[str, Any]:
    """A client session of ``role`` connecting to the router at ``connect``."""
    if role not in ROLES:
        raise ValueError(f"role {role!r} must be one of {', '.join(ROLES)}")
    return {
        "mode": "client",
        "connect": {"endpoints": list(connect)},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"tls": _tls(folder, role, listen=False)}},
    }


def write_config(path: Path, config: Mapping[str, Any]) -> Path:
    path.write_text(json.dumps(config, indent=2) + "\n", encoding="utf-8")
    return path
