"""Connection strings, spelled as pymavlink spells them, checked before anything opens."""

from __future__ import annotations

from dataclasses import dataclass

from links.errors import UserError

NETWORK_KINDS = ("tcpin", "tcp", "udpin", "udpout")
DEFAULT_BAUD = 921600

EXPECTED = (
    "tcpin:HOST:PORT, tcp:HOST:PORT, udpin:HOST:PORT, udpout:HOST:PORT "
    "or a serial DEVICE[,BAUD] such as /dev/ttyACM0,921600"
)


@dataclass(frozen=True)
class LinkUrl:
    """A parsed connection string: ``kind`` is one of NETWORK_KINDS or ``serial``."""

    kind: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = DEFAULT_BAUD

    @property
    def text(self) -> str:
        """The string pymavlink's ``mavlink_connection`` takes for this link."""
        if self.kind == "serial":
            return f"{self.device},{self.baud}"
        return f"{self.kind}:{self.host}:{self.port}"

    @property
    def is_stream(self) -> bool:
        """True for TCP and serial: byte streams that can drop and come back."""
        return self.kind in ("tcp", "tcpin", "serial")


def parse_url(url: str, role: str = "flight controller link") -> LinkUrl:
    """Parse ``url``; raise UserError naming ``role``, the bad part and the accepted forms."""
    text = url.strip()
    if not text:
        raise UserError(f"{role}: empty connection string; expected {EXPECTED}")
    head, sep, rest = text.partition(":")
    if sep and head in NETWORK_KINDS:
        host, sep2, port_s = rest.rpartition(":")
        if not sep2 or not host:
            raise UserError(f"{role} {url!r}: no HOST:PORT; expected {EXPECTED}")
        try:
            port = int(port_s)
        except ValueError:
            port = -1
        if not 0 <= port <= 65535 or (port == 0 and head != "tcpin" and head != "udpin"):
            raise UserError(f"{role} {url!r}: bad port {port_s!r}; expected 1..65535")
        return LinkUrl(kind=head, host=host, port=port)
    if sep and head in ("udp", "udpbcast", "uds", "unix", "ws", "wss", "wsserver", "mcast"):
        raise UserError(f"{role} {url!r}: {head}: is not supported; {EXPECTED}")
    device, comma, baud_s = text.rpartition(",")
    if not comma:
        device, baud_s = text, str(DEFAULT_BAUD)
    try:
        baud = int(baud_s)
    except ValueError:
        baud = -1
    if baud <= 0:
        raise UserError(f"{role} {url!r}: bad baud rate {baud_s!r}; {EXPECTED}")
    if not device.startswith("/") and not device.upper().startswith("COM"):
        raise UserError(f"{role} {url!r}: not a known form; expected {EXPECTED}")
    return LinkUrl(kind="serial", device=device, baud=baud)


LISTENING_KINDS = ("tcpin", "udpin")


def is_loopback_host(host: str) -> bool:
    """True when ``host`` names only this machine's loopback (127.0.0.0/8, ::1,
    localhost); an empty host and 0.0.0.0 or :: (every interface) are not."""
    import ipaddress
    import socket

    name = host.strip().strip("[]")
    if not name:
        return False
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        pass
    if name.lower() == "localhost":
        return True
    try:
        infos = socket.getaddrinfo(name, None, proto=socket.IPPROTO_TCP)
    except (OSError, UnicodeError):
        return False
    return bool(infos) and all(ipaddress.ip_address(i[4][0]).is_loopback for i in infos)


def exposure_warning(url: LinkUrl, option: str, what: str) -> str | None:
    """One line when ``url`` listens on an address other hosts can reach, else None.

    ``option`` is how the user gave it (``--fc``), ``what`` what a stranger connecting
    there could do (send actuator commands, command the flight computer...).
    """
    if url.kind not in LISTENING_KINDS or is_loopback_host(url.host):
        return None
    if url.host.strip().strip("[]") in ("", "0.0.0.0", "::"):
        where = "every network interface"
    else:
        where = f"{url.host}, an address reachable from the network"
    return (
        f"warning: {option} {url.text} listens on {where}: any host that can reach this "
        f"machine on port {url.port} can {what}; use {url.kind}:127.0.0.1:{url.port} "
        "unless the peer runs on another host"
    )
