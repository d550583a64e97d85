"""Authenticated commands and transport security for the gateway.

* :mod:`.pki` — a small certificate authority (the ``openssl`` CLI, no Python crypto
  dependency): CA, router and client certificates, and the MAVLink signing secret;
* :mod:`.mavsign` — MAVLink 2 message signing: load the secret, refuse unsigned or
  wrongly signed commands, count what was refused;
* :mod:`.zenoh_acl` — Zenoh TLS (mutual, certificate common names as identities) and
  an access-control config that lets the top-side subscribe and only the operator
  send commands.

``seaskin-gateway keys generate --out secrets/`` (``commands/keys.py``) ties them
together. Keys are secrets: never commit them (``/secrets/`` is git-ignored).
"""
