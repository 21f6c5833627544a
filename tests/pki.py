"""A throw-away PKI for the TLS tests, made with the openssl command line."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path


def have_openssl() -> bool:
    return shutil.which("openssl") is not None


def _run(*args: str, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True, timeout=60)


def make_ca(d: Path, name: str = "ca") -> None:
    _run("req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-256", "-nodes",
         "-keyout", f"{name}.key", "-out", f"{name}.pem", "-days", "2", "-subj",
         f"/CN=swingloop test {name}", cwd=d)


def make_cert(d: Path, cn: str, *, ca: str = "ca", server: bool = False) -> None:
    """certs <cn>.key/<cn>.pem signed by <ca>; servers get SAN 127.0.0.1 and localhost."""
    _run("req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-256", "-nodes", "-keyout",
         f"{cn}.key", "-out", f"{cn}.csr", "-subj", f"/CN={cn}", cwd=d)
    ext = d / f"{cn}.ext"
    san = "subjectAltName=IP:127.0.0.1,DNS:localhost\n" if server else ""
    ext.write_text(san + "basicConstraints=CA:FALSE\n"
                   "extendedKeyUsage=serverAuth,clientAuth\n")
    _run("x509", "-req", "-in", f"{cn}.csr", "-CA", f"{ca}.pem", "-CAkey", f"{ca}.key",
         "-CAcreateserial", "-out", f"{cn}.pem", "-days", "2", "-extfile", ext.name, cwd=d)


def make_pki(d: Path, clients: tuple[str, ...]) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    make_ca(d)
    make_cert(d, "plant", server=True)
    for c in clients:
        make_cert(d, c)
    make_ca(d, "rogue")
    make_cert(d, "rogue_client", ca="rogue")
    return d
