"""Who is in the fleet and where: the PEERS record of endpoints and CurveZMQ public keys.

A PEERS file maps every agent id to the endpoint its agent binds (``tcp://host:port``) and,
for a members-only fleet, its CurveZMQ public key (Z85 text)::

    {"0": {"endpoint": "tcp://10.0.0.11:5550", "public_key": "rq:rM>}U?@Lns47E1%kR.o@n%FcmmsL/@{H8]yf7"},
     "1": {"endpoint": "tcp://10.0.0.12:5551", "public_key": "..."}}

It is public: each host also holds its own agent's secret key in a file of its own
(:func:`make_keys` writes both with pyzmq's certificate format).  CURVE is on by default as
soon as one endpoint is off loopback (:func:`curve_default`): a process without a member's
secret key can then neither read a broadcast nor send one an agent accepts.

References
----------
Hintjens, "CurveZMQ", rfc.zeromq.org/spec/26; the ZeroMQ Authentication Protocol (ZAP),
rfc.zeromq.org/spec/27.
"""

from __future__ import annotations

import ipaddress
import json
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from dpdesign.core.errors import DpdesignInputError, explain
from dpdesign.core.validation import describe

__all__ = ["Peer", "curve_default", "is_loopback", "load_peers", "make_keys", "parse_endpoint", "peers_record"]

_ENDPOINT = re.compile(r"^tcp://(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.\-]+):(?P<port>[0-9]{1,5})$")
_Z85_KEY = re.compile(r"^[0-9A-Za-z.\-:+=^!/*?&<>()\[\]{}@%$#]{40}$")


@dataclass(frozen=True)
class Peer:
    """One agent's endpoint and, for CURVE, its public key (Z85 text, 40 characters)."""

    endpoint: str
    public_key: str | None = None

    @property
    def host(self) -> str:
        """The endpoint's host."""
        return parse_endpoint(self.endpoint)[0]


def parse_endpoint(endpoint: Any, name: str = "endpoint") -> tuple[str, int]:
    """``tcp://host:port`` as (host, port); anything else is refused (peers must be able to connect to it)."""
    match = _ENDPOINT.match(endpoint) if isinstance(endpoint, str) else None
    port = int(match["port"]) if match else 0
    if not match or not 1 <= port <= 65535:
        raise DpdesignInputError(explain(name, "an endpoint tcp://HOST:PORT with a port in 1..65535", describe(endpoint),
                                         "Pass e.g. 'tcp://10.0.0.11:5550' (the address this agent's host binds)."))
    return match["host"].strip("[]"), port


def is_loopback(endpoint: str) -> bool:
    """True when the endpoint's host is a loopback address (127.0.0.0/8, ::1) or ``localhost``."""
    host = parse_endpoint(endpoint)[0]
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def curve_default(endpoints: Mapping[int, str]) -> bool:
    """CURVE on unless every endpoint is on loopback."""
    return not all(is_loopback(e) for e in endpoints.values())


def load_peers(source: Any, N: int, name: str = "--peers") -> dict[int, Peer]:
    """Read a PEERS record (a path to JSON, or the mapping itself): every agent 0..N-1 exactly once.

    An entry is ``"tcp://host:port"`` or ``{"endpoint": ..., "public_key": ...}``; either every
    entry has a public key (a members-only fleet) or none has.
    """
    data = source
    if isinstance(source, (str, os.PathLike)):
        try:
            with open(source, encoding="utf-8") as fh:
                data = json.load(fh)
        except (OSError, ValueError) as exc:
            raise DpdesignInputError(explain(name, "a readable JSON file mapping agent ids to endpoints", repr(str(source)),
                                             f"Write one with dpdesign.runtime.peers.peers_record ({type(exc).__name__}).")) from None
    if not isinstance(data, Mapping):
        raise DpdesignInputError(explain(name, "a mapping {agent id: endpoint}", describe(data), "See docs/deploying.rst."))
    peers: dict[int, Peer] = {}
    for key, entry in data.items():
        try:
            i = int(key)
        except (TypeError, ValueError):
            raise DpdesignInputError(explain(name, "agent ids 0..N-1 as keys", describe(key), "Key each entry by its agent id.")) from None
        if isinstance(entry, str):
            entry = {"endpoint": entry}
        if not isinstance(entry, Mapping) or "endpoint" not in entry:
            raise DpdesignInputError(explain(f"{name}[{i}]", "an endpoint or {endpoint, public_key}", describe(entry),
                                             "Give every agent its endpoint tcp://host:port."))
        parse_endpoint(entry["endpoint"], f"{name}[{i}]")
        key_text = entry.get("public_key")
        if key_text is not None and not (isinstance(key_text, str) and _Z85_KEY.match(key_text)):
            raise DpdesignInputError(explain(f"{name}[{i}].public_key", "a CurveZMQ public key, 40 characters of Z85",
                                             describe(key_text), "Copy the key make_keys wrote (or zmq.curve_keypair())."))
        peers[i] = Peer(entry["endpoint"], key_text)
    if sorted(peers) != list(range(N)):
        raise DpdesignInputError(explain(name, f"exactly the agents 0..{N - 1}", f"agents {sorted(peers)}",
                                         "List every agent of the design once."))
    keyed = {p.public_key is not None for p in peers.values()}
    if len(keyed) > 1:
        raise DpdesignInputError(explain(name, "a public key for every agent or for none", "keys for some agents only",
                                         "Add the missing public keys (make_keys), or remove all of them."))
    if len({p.endpoint for p in peers.values()}) < N:
        raise DpdesignInputError(explain(name, "a distinct endpoint per agent", "two agents on one endpoint", "Give each agent its own port."))
    return peers


def make_keys(folder: str | os.PathLike, N: int) -> tuple[dict[int, str], dict[int, str]]:
    """A CurveZMQ key pair per agent in ``folder``: (public keys as Z85 text, paths of the secret-key files).

    Each ``agent-I.key_secret`` goes to agent I's host only; the public keys go into PEERS.
    """
    import zmq.auth

    os.makedirs(folder, exist_ok=True)
    public, secret = {}, {}
    for i in range(N):
        pub_file, sec_file = zmq.auth.create_certificates(os.fspath(folder), f"agent-{i}")
        os.chmod(sec_file, 0o600)
        public[i] = zmq.auth.load_certificate(pub_file)[0].decode("ascii")
        secret[i] = sec_file
    return public, secret


def peers_record(endpoints: Mapping[int, str], public_keys: Mapping[int, str] | None = None) -> dict[str, Any]:
    """The JSON record of a PEERS file from endpoints and (optionally) public keys."""
    return {str(i): ({"endpoint": e} if public_keys is None else {"endpoint": e, "public_key": public_keys[i]})
            for i, e in sorted(endpoints.items())}


def load_secret_key(path: Any, peer: Peer, name: str = "--key") -> tuple[bytes, bytes]:
    """(public, secret) of a pyzmq certificate file, checked against the agent's public key in PEERS."""
    import zmq.auth

    try:
        public, secret = zmq.auth.load_certificate(os.fspath(path))
    except (OSError, ValueError, TypeError) as exc:
        raise DpdesignInputError(explain(name, "the agent's secret-key file (agent-I.key_secret of make_keys)", repr(path),
                                         f"Pass the file written for this agent ({type(exc).__name__}).")) from None
    if secret is None or public.decode("ascii") != peer.public_key:
        raise DpdesignInputError(explain(name, "the secret key of this agent's public key in PEERS", "another key (or no secret)",
                                         "Pass agent-I.key_secret for the --id you run."))
    return public, secret
