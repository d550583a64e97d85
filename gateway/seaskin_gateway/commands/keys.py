"""Generate the keys that authenticate commands and Zenoh sessions.

    seaskin-gateway keys generate --out secrets/ [--san rov.local --san 192.168.2.2]
                                  [--endpoint tls/192.168.2.2:7447]

writes into OUT (mode 0700; private keys 0600):

* ``mavlink.key`` — the MAVLink 2 signing secret (64 hex digits); give the same file to
  the ground station (or use ``passphrase:…`` in it on both sides);
* ``ca.crt``/``ca.key`` — the certificate authority (keep ``ca.key`` off the vehicle);
* ``router``, ``gateway``, ``topside``, ``operator`` ``.crt``/``.key`` — one certificate
  per identity; its common name is what the router's access control matches;
* ``zenoh-router.json5`` and ``zenoh-<role>.json5`` — ready Zenoh configs (mutual TLS,
  access control, no scouting) for ``--zenoh FILE``.

Never commit OUT (``/secrets/`` is git-ignored). Existing keys are kept unless --force.
"""

from __future__ import annotations

import argparse

NAME = "keys"
HELP = "generate the MAVLink signing key, a CA and Zenoh TLS certificates + ACL configs"

DEFAULT_SANS = ("localhost", "127.0.0.1")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=("generate",), help="what to do")
    parser.add_argument("--out", required=True, help="folder for the keys (created 0700)")
    parser.add_argument("--san", action="append", default=[], metavar="NAME",
                        help="extra DNS name or IP address the router is reached at "
                        "(repeatable; localhost and 127.0.0.1 are always included)")
    parser.add_argument("--endpoint", action="append", default=[], metavar="ENDPOINT",
                        help="router endpoint for the configs (default tls/localhost:7447)")
    parser.add_argument("--force", action="store_true", help="replace existing keys")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..security import pki, zenoh_acl

    out = Path(args.out).expanduser().resolve()
    sans = [*DEFAULT_SANS, *args.san]
    endpoints = args.endpoint or ["tls/localhost:7447"]
    for e in endpoints:
        if not e.startswith("tls/"):
            raise pki.KeyGenerationError(
                f"--endpoint {e!r}: the secured router listens on tls/HOST:PORT")
    pki.secure_dir(out)
    pki.write_signing_key(out / pki.MAVLINK_KEY_FILE, force=args.force)
    ca = pki.make_ca(out, force=args.force)
    made = [pki.make_leaf(ca, out, "router", sans, force=args.force)]
    made += [pki.make_leaf(ca, out, role, force=args.force) for role in zenoh_acl.ROLES]
    zenoh_acl.write_config(out / "zenoh-router.json5", zenoh_acl.router_config(out, endpoints))
    for role in zenoh_acl.ROLES:
        zenoh_acl.write_config(out / f"zenoh-{role}.json5",
                               zenoh_acl.client_config(out, role, endpoints))
    print(f"keys written to {out} (keep them secret, never commit them)")
    print(f"  MAVLink signing key  {out / pki.MAVLINK_KEY_FILE}")
    print(f"  CA                   {ca.cert}  sha256 {pki.fingerprint(ca.cert)[:23]}…")
    for leaf in made:
        print(f"  {leaf.name:<20} {leaf.cert}")
    print(f"  Zenoh configs        {out}/zenoh-{{router,{','.join(zenoh_acl.ROLES)}}}.json5 "
          f"(router at {', '.join(endpoints)})")
    return 0
