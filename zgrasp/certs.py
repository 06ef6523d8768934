"""``grasp certs``: a small certificate authority and one certificate per service, for mTLS.

Runs the ``openssl`` command line (the ``cryptography`` package is not a dependency). What it runs,
for a CA and each name N (EC P-256 keys, PEM files under ``--out``):

    openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes \\
        -keyout ca.key -out ca.pem -days DAYS -subj /CN=zgrasp-ca
    openssl req -new -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes \\
        -keyout N.key -out N.csr -subj /CN=N
    openssl x509 -req -in N.csr -CA ca.pem -CAkey ca.key -CAcreateserial -days DAYS \\
        -out N.pem -extfile N.ext      # N.ext: SANs DNS:N (+ the router's --hosts), client+server auth

The certificate's common name is the service name: the router's access-control profile
(``config/zenoh/secure-router.json5``) matches it in ``cert_common_names``. Beside the PEM files it
writes one Zenoh config per name (``N.json5``), the profile with this directory's paths filled in,
ready for ``--zenoh-config`` / ``$ZGRASP_ZENOH_CONFIG``.
"""

from __future__ import annotations

import argparse
import ipaddress
import json
import subprocess
import sys
from pathlib import Path

from zgrasp.common.config import CONFIG_DIR
from zgrasp.common.keys import SERVICES

PROFILE_DIR = CONFIG_DIR / "zenoh"
ROUTER_PROFILE = PROFILE_DIR / "secure-router.json5"
CLIENT_PROFILE = PROFILE_DIR / "secure-client.json5"
OPERATOR = "operator"  # the person's own client: grasp run / bench / status
DEFAULT_NAMES = ("router", *SERVICES, OPERATOR)
DEFAULT_HOSTS = ("127.0.0.1", "localhost")
CA_NAME = "zgrasp-ca"
EC_KEY = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
PLACEHOLDERS = ("${ca}", "${cert}", "${key}")


class CertError(RuntimeError):
    """openssl failed or is missing."""


def _openssl(*args: str) -> None:
    try:
        subprocess.run(["openssl", *args], check=True, capture_output=True, text=True)
    except FileNotFoundError as e:
        raise CertError("openssl not found: install it (Debian: apt-get install openssl)") from e
    except subprocess.CalledProcessError as e:
        raise CertError(f"openssl {args[0]} failed: {e.stderr.strip().splitlines()[-1] if e.stderr.strip() else e}") from e


def _san(name: str, hosts: tuple[str, ...]) -> str:
    entries = [name, *hosts]
    return ",".join(f"IP:{h}" if _is_ip(h) else f"DNS:{h}" for h in dict.fromkeys(entries))


def _is_ip(text: str) -> bool:
    try:
        ipaddress.ip_address(text)
        return True
    except ValueError:
        return False


def make_ca(out: Path, days: int) -> None:
    """The CA's key and self-signed certificate (``ca.key``, ``ca.pem``), unless already there."""
    if (out / "ca.pem").exists() and (out / "ca.key").exists():
        return
    _openssl("req", "-x509", *EC_KEY, "-keyout", str(out / "ca.key"), "-out", str(out / "ca.pem"),
             "-days", str(days), "-subj", f"/CN={CA_NAME}")


def make_cert(out: Path, name: str, hosts: tuple[str, ...], days: int) -> None:
    """``name.key`` and ``name.pem`` signed by the CA, common name ``name``, usable both ways."""
    csr, ext = out / f"{name}.csr", out / f"{name}.ext"
    _openssl("req", "-new", *EC_KEY, "-keyout", str(out / f"{name}.key"), "-out", str(csr), "-subj", f"/CN={name}")
    ext.write_text("basicConstraints=CA:FALSE\nkeyUsage=digitalSignature,keyEncipherment\n"
                   f"extendedKeyUsage=serverAuth,clientAuth\nsubjectAltName={_san(name, hosts)}\n")
    _openssl("x509", "-req", "-in", str(csr), "-CA", str(out / "ca.pem"), "-CAkey", str(out / "ca.key"),
             "-CAcreateserial", "-days", str(days), "-out", str(out / f"{name}.pem"), "-extfile", str(ext))
    csr.unlink()
    ext.unlink()


def render_profile(profile: Path, out: Path, name: str) -> Path:
    """``out/name.json5``: the profile with ``${ca}``, ``${cert}``, ``${key}`` set to this name's files."""
    text = profile.read_text()
    for placeholder, file in zip(PLACEHOLDERS, ("ca.pem", f"{name}.pem", f"{name}.key")):
        text = text.replace(placeholder, json.dumps(str((out / file).resolve()))[1:-1])
    path = out / f"{name}.json5"
    path.write_text(text)
    return path


def make_all(out: Path, names: tuple[str, ...] = DEFAULT_NAMES, hosts: tuple[str, ...] = DEFAULT_HOSTS,
             days: int = 825) -> list[Path]:
    """The CA, a certificate and a Zenoh config for each name (the router's from the router profile)."""
    out.mkdir(parents=True, exist_ok=True)
    make_ca(out, days)
    configs = []
    for name in names:
        make_cert(out, name, hosts if name == "router" else (), days)
        configs.append(render_profile(ROUTER_PROFILE if name == "router" else CLIENT_PROFILE, out, name))
    (out / "ca.key").chmod(0o600)
    return configs


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="grasp certs", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="certs", help="directory for the CA, certificates and configs")
    parser.add_argument("--names", default=",".join(DEFAULT_NAMES),
                        help="comma-separated common names (the ACL profile lists the services and 'operator')")
    parser.add_argument("--hosts", default=",".join(DEFAULT_HOSTS),
                        help="the router's host names / IPs clients connect to (its certificate's SANs)")
    parser.add_argument("--days", type=int, default=825)
    args = parser.parse_args(argv)
    names = tuple(n for n in args.names.split(",") if n)
    bad = [n for n in names if not n.replace("-", "").replace("_", "").isalnum()]
    if bad:
        print(f"grasp certs: names must be letters, digits, '-' or '_': {', '.join(bad)}", file=sys.stderr)
        return 2
    try:
        configs = make_all(Path(args.out), names, tuple(h for h in args.hosts.split(",") if h), args.days)
    except CertError as e:
        print(f"grasp certs: {e}", file=sys.stderr)
        return 1
    print(f"CA and certificates in {args.out}/; Zenoh configs: {' '.join(str(c) for c in configs)}")
    return 0
