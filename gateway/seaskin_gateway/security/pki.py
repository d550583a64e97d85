"""Key and certificate generation with the ``openssl`` command-line tool.

ECDSA P-256 keys (PKCS#8 PEM, which rustls/Zenoh read), a self-signed CA, and leaf
certificates for ``serverAuth`` and ``clientAuth`` whose common name is the identity
Zenoh's access control matches (``cert_common_names``). Private keys are written 0600
in a 0700 folder; existing files are never overwritten unless asked.
"""

from __future__ import annotations

import os
import secrets
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from ipaddress import ip_address
from pathlib import Path

from ..core.errors import SeaskinError

CA_NAME = "ca"
MAVLINK_KEY_FILE = "mavlink.key"
CA_DAYS = 3650
LEAF_DAYS = 825
_CURVE = ("-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1")


class KeyGenerationError(SeaskinError):
    """Keys cannot be generated or read (openssl missing, file exists, bad key file)."""


@dataclass(frozen=True)
class Identity:
    """A certificate and its private key, named by the certificate's common name."""

    name: str
    cert: Path
    key: Path


def openssl() -> str:
    exe = shutil.which("openssl")
    if exe is None:
        raise KeyGenerationError("the `openssl` command is not installed (apt-get install openssl)")
    return exe


def _run(args: Sequence[str]) -> None:
    proc = subprocess.run([openssl(), *args], capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        raise KeyGenerationError(f"openssl {args[0]} failed: {last}")


def _fresh(paths: Sequence[Path], force: bool) -> None:
    existing = [p for p in paths if p.exists()]
    if existing and not force:
        raise KeyGenerationError(f"{existing[0]} already exists; pass --force to replace the keys "
                        "(every peer then needs the new ones)")


def _private(path: Path) -> None:
    os.chmod(path, 0o600)


def secure_dir(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    os.chmod(path, 0o700)
    return path


def make_ca(out: Path, *, force: bool = False, common_name: str = "seaskin-ca") -> Identity:
    ca = Identity(common_name, out / f"{CA_NAME}.crt", out / f"{CA_NAME}.key")
    _fresh([ca.cert, ca.key], force)
    secure_dir(out)
    _run(["req", "-x509", *_CURVE, "-nodes", "-keyout", str(ca.key), "-out", str(ca.cert),
          "-days", str(CA_DAYS), "-subj", f"/CN={common_name}",
          "-addext", "basicConstraints=critical,CA:TRUE",
          "-addext", "keyUsage=critical,keyCertSign,cRLSign"])
    _private(ca.key)
    return ca


def san_entries(names: Sequence[str]) -> str:
    """``subjectAltName`` value: each name as IP: or DNS: as it parses."""
    out = []
    for n in dict.fromkeys(names):
        try:
            ip_address(n)
            out.append(f"IP:{n}")
        except ValueError:
            out.append(f"DNS:{n}")
    return ",".join(out)


def make_leaf(ca: Identity, out: Path, name: str, sans: Sequence[str] = (), *,
              force: bool = False) -> Identity:
    """A certificate for ``name`` signed by ``ca``, valid for both TLS roles."""
    leaf = Identity(name, out / f"{name}.crt", out / f"{name}.key")
    _fresh([leaf.cert, leaf.key], force)
    secure_dir(out)
    with tempfile.TemporaryDirectory() as tmp:
        csr = Path(tmp) / "req.csr"
        ext = Path(tmp) / "ext.cnf"
        ext.write_text("basicConstraints=critical,CA:FALSE\n"
                       "keyUsage=critical,digitalSignature\n"
                       "extendedKeyUsage=serverAuth,clientAuth\n"
                       f"subjectAltName={san_entries([name, *sans])}\n")
        _run(["req", *_CURVE, "-nodes", "-keyout", str(leaf.key), "-out", str(csr),
              "-subj", f"/CN={name}"])
        _private(leaf.key)
        _run(["x509", "-req", "-in", str(csr), "-CA", str(ca.cert), "-CAkey", str(ca.key),
              "-set_serial", str(secrets.randbits(63)), "-days", str(LEAF_DAYS),
              "-out", str(leaf.cert), "-extfile", str(ext)])
    return leaf


def fingerprint(cert: Path) -> str:
    proc = subprocess.run([openssl(), "x509", "-in", str(cert), "-noout", "-fingerprint",
                           "-sha256"], capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise KeyGenerationError(f"{cert}: not a readable certificate")
    return proc.stdout.strip().split("=", 1)[-1]


def verify(ca: Path, cert: Path) -> bool:
    """True if ``cert`` chains to ``ca`` (``openssl verify``)."""
    proc = subprocess.run([openssl(), "verify", "-CAfile", str(ca), str(cert)],
                          capture_output=True, text=True, check=False)
    return proc.returncode == 0


def write_signing_key(path: Path, *, force: bool = False) -> bytes:
    """A fresh 32-byte MAVLink 2 signing secret, written as 64 hex digits (0600)."""
    _fresh([path], force)
    secure_dir(path.parent)
    key = secrets.token_bytes(32)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(key.hex() + "\n")
    return key
