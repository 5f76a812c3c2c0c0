"""Stations and the fleet over Zenoh TLS with client certificates (docs/fleet.md,
"Security"): the set-up the docs show, with certificates made by openssl here."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest
import zenoh
from fleet_helpers import free_port, wait_until

from ergoglove.fleet.zconfig import Security, make_config

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None
                                and os.environ.get("CI") != "true",
                                reason="needs the openssl command to make certificates")


def _ca(d: Path, name: str) -> None:
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days",
                    "2", "-subj", f"/CN={name}", "-keyout", str(d / f"{name}.key"),
                    "-out", str(d / f"{name}.pem")], check=True, capture_output=True)


def _cert(d: Path, ca: str, name: str) -> Security:
    ext = d / "ext"
    ext.write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
    subprocess.run(["openssl", "req", "-newkey", "rsa:2048", "-nodes", "-subj",
                    f"/CN={name}", "-keyout", str(d / f"{name}.key"), "-out",
                    str(d / f"{name}.csr")], check=True, capture_output=True)
    subprocess.run(["openssl", "x509", "-req", "-in", str(d / f"{name}.csr"), "-CA",
                    str(d / f"{ca}.pem"), "-CAkey", str(d / f"{ca}.key"),
                    "-CAcreateserial", "-days", "2", "-extfile", str(ext), "-out",
                    str(d / f"{name}.pem")], check=True, capture_output=True)
    return Security(tls_ca=str(d / f"{ca}.pem"), tls_cert=str(d / f"{name}.pem"),
                    tls_key=str(d / f"{name}.key"))


def test_tls_with_client_certificates(tmp_path: Path) -> None:
    _ca(tmp_path, "plant-ca")
    _ca(tmp_path, "other-ca")
    fleet_sec = _cert(tmp_path, "plant-ca", "fleet")
    good = _cert(tmp_path, "plant-ca", "press-1")
    stranger = _cert(tmp_path, "other-ca", "press-9")
    port = free_port()
    fz = zenoh.open(make_config(listen=[f"tls/127.0.0.1:{port}"], security=fleet_sec))
    got: list[bytes] = []
    sub = fz.declare_subscriber("ergoglove/**", lambda s: got.append(s.payload.to_bytes()))
    # The stranger trusts the plant's CA (so only the fleet's check of its certificate
    # can keep it out); the plain one speaks TCP to the TLS port.
    stranger = Security(tls_ca=good.tls_ca, tls_cert=stranger.tls_cert,
                        tls_key=stranger.tls_key)
    sessions = {
        "good": zenoh.open(make_config(connect=[f"tls/localhost:{port}"], security=good)),
        "stranger": zenoh.open(make_config(connect=[f"tls/localhost:{port}"],
                                           security=stranger)),
        "plain": zenoh.open(make_config(connect=[f"tcp/127.0.0.1:{port}"])),
    }
    try:
        def arrives(name: str, timeout: float) -> bool:
            msg = name.encode()
            return wait_until(lambda: (sessions[name].put("ergoglove/plant/x/status", msg),
                                       msg in got)[1], timeout)
        assert arrives("good", 5)
        assert not arrives("stranger", 1.0)
        assert not arrives("plain", 1.0)
    finally:
        sub.undeclare()
        for z in (*sessions.values(), fz):
            z.close()
