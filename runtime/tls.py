"""A certificate authority made for one run, for Zenoh's TLS transport (docs/runtime.md,
"Security").

:func:`run_authority` asks ``openssl`` for a fresh P-256 CA (or takes the user's, named by
``security.tls_ca`` / ``tls_ca_key``) and a router certificate for ``127.0.0.1`` signed by
it, in a private temporary directory that is removed before it returns: the keys then live
only in memory, and reach Zenoh as base64 config values
(``transport/link/tls/*_base64``), never as files. Clients get only the CA certificate.
"""

from __future__ import annotations

import base64
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

#: the certificates are good for this many days (a run is shorter)
DAYS = 2


class TlsError(RuntimeError):
    """The run's certificates could not be made."""


@dataclass(frozen=True)
class Authority:
    """PEM bytes: the run's CA certificate, and the router's key and certificate."""

    ca_pem: bytes
    router_key_pem: bytes = field(repr=False)
    router_cert_pem: bytes = field(repr=False)

    @staticmethod
    def b64(pem: bytes) -> str:
        return base64.b64encode(pem).decode("ascii")


def _openssl(*args: str, cwd: Path) -> None:
    exe = shutil.which("openssl")
    if exe is None:
        raise TlsError("security.tls needs the openssl command, which is not installed")
    done = subprocess.run([exe, *args], cwd=cwd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["?"])[-1]
        raise TlsError(f"openssl {args[0]}: {last}")


def run_authority(host: str = "127.0.0.1", ca: tuple[str, str] | None = None) -> Authority:
    """A router certificate for ``host`` (an IP address), signed by a new CA or by ``ca``
    (paths of a PEM CA certificate and its key, read once: the copies are removed with the
    temporary directory)."""
    tmp = Path(tempfile.mkdtemp(prefix="ng-tls-"))
    try:
        curve = ("-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes")
        if ca is None:
            _openssl("req", "-x509", *curve, "-keyout", "ca.key", "-out", "ca.pem",
                     "-days", str(DAYS), "-subj", "/CN=netguide-run-ca", cwd=tmp)  # fmt: skip
        else:
            try:
                (tmp / "ca.pem").write_bytes(Path(ca[0]).read_bytes())
                (tmp / "ca.key").write_bytes(Path(ca[1]).read_bytes())
            except OSError as err:
                raise TlsError(f"security.tls_ca: {err.strerror}: {err.filename}") from None
            (tmp / "ca.key").chmod(0o600)
        _openssl("req", *curve, "-keyout", "router.key", "-out", "router.csr",
                 "-subj", f"/CN={host}", cwd=tmp)  # fmt: skip
        (tmp / "ext.cnf").write_text(
            f"subjectAltName=IP:{host}\nbasicConstraints=CA:FALSE\n"
            "keyUsage=digitalSignature\nextendedKeyUsage=serverAuth\n"
        )
        _openssl("x509", "-req", "-in", "router.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
                 "-CAcreateserial", "-out", "router.pem", "-days", str(DAYS),
                 "-extfile", "ext.cnf", cwd=tmp)  # fmt: skip
        return Authority(
            ca_pem=(tmp / "ca.pem").read_bytes(),
            router_key_pem=(tmp / "router.key").read_bytes(),
            router_cert_pem=(tmp / "router.pem").read_bytes(),
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
