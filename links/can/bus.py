"""Open a python-can bus from ``INTERFACE:CHANNEL`` with clear errors when it cannot be had."""

from __future__ import annotations

import contextlib
import gc
import logging
import queue
import re
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import can
from can.interfaces.virtual import VirtualBus

from links.can.config import CanConfig
from links.errors import UserError


def parse_can_url(url: str) -> tuple[str, str]:
    """Split ``INTERFACE:CHANNEL`` (the channel may itself hold colons: ``slcan:/dev/ttyACM0``)."""
    interface, sep, channel = url.partition(":")
    if not sep or not interface or not channel:
        raise UserError(
            f"CAN bus {url!r}: expected INTERFACE:CHANNEL, e.g. socketcan:can0 or virtual:bench"
        )
    return interface.strip(), channel.strip()


def socketcan_bitrate(channel: str, sysfs: Path = Path("/sys/class/net")) -> int | None:
    """The bitrate the kernel has set on a SocketCAN interface, or None if it cannot be read.

    Read from sysfs, else from ``ip -details link show``; a vcan interface has none.
    """
    try:
        text = (sysfs / channel / "can" / "bittiming" / "bitrate").read_text().strip()
        return int(text)
    except (OSError, ValueError):
        pass
    try:
        out = subprocess.run(
            ["ip", "-details", "link", "show", channel],
            capture_output=True,
            text=True,
            timeout=2.0,
            check=False,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    m = re.search(r"\bbitrate (\d+)", out)
    return int(m.group(1)) if m else None


class DropMessages(logging.Filter):
    """Drops a library logger's records whose message holds one of ``fragments``."""

    def __init__(self, *fragments: str) -> None:
        super().__init__()
        self.fragments = fragments

    def filter(self, record: logging.LogRecord) -> bool:
        """False for the records to drop."""
        text = record.getMessage()
        return not any(f in text for f in self.fragments)


# python-can's PCAN module warns at import that an optional package it never needs here is
# missing; it says nothing about the bus the user asked for
logging.getLogger("can.pcan").addFilter(DropMessages("uptime library not available"))


@contextlib.contextmanager
def _half_built_bus_quiet() -> Iterator[None]:
    """A bus whose constructor failed half-way is collected unshut, and python-can warns
    "... was not properly shut down" about an object we never had; keep that warning out
    of the way while it goes (a bus we did open and forget still warns)."""
    drop = DropMessages("was not properly shut down")
    logger = logging.getLogger("can.bus")
    logger.addFilter(drop)
    try:
        yield
    finally:
        logger.removeFilter(drop)


def _stderr(text: str) -> None:
    print(f"warning: {text}", file=sys.stderr)


def open_bus(
    interface: str,
    channel: str,
    bitrate: int | None = None,
    warn: Callable[[str], None] = _stderr,
    **options: object,
) -> can.BusABC:
    """Open ``can.Bus(interface=..., channel=...)``; any failure becomes a UserError.

    For SocketCAN the bitrate is the kernel's (``ip link set CH type can bitrate N``), not
    an argument: it is read back and a mismatch with ``bitrate`` is reported via ``warn``.
    """
    kwargs = dict(options)
    if bitrate and interface not in ("socketcan", "virtual"):
        kwargs["bitrate"] = bitrate
    detail = None
    with _half_built_bus_quiet():
        try:
            if interface == "udp_multicast":  # python-can's wire, our reading of it
                from links.can.udp_bus import UdpMulticastBus

                bus = UdpMulticastBus(channel, **kwargs)
            else:
                bus = can.Bus(interface=interface, channel=channel, **kwargs)
        except (can.CanError, OSError, ImportError, ValueError, TypeError) as exc:
            detail = str(exc) or type(exc).__name__
        if detail is not None:
            gc.collect()  # the half-built bus goes now, while its warning is dropped
    if detail is not None:
        hint = ""
        if interface == "socketcan":
            hint = (
                "; SocketCAN needs a Linux kernel with CAN support and the interface up"
                f" (ip link set {channel} type can bitrate {bitrate or 1000000};"
                f" ip link set {channel} up)"
            )
        raise UserError(
            f"cannot open CAN interface {interface!r} channel {channel!r}: {detail}{hint};"
            " for a loopback bench without hardware use --can virtual:NAME"
        )
    if interface == "socketcan" and bitrate:
        actual = socketcan_bitrate(channel)
        if actual is not None and actual != bitrate:
            warn(
                f"CAN {channel} runs at {actual} bit/s, the config says {bitrate}"
                f" (SocketCAN ignores the configured bitrate; set it with ip link)"
            )
    return bus


def open_bus_url(
    url: str, bitrate: int | None = None, warn: Callable[[str], None] = _stderr, **options: object
) -> can.BusABC:
    """``open_bus`` from ``INTERFACE:CHANNEL``."""
    interface, channel = parse_can_url(url)
    return open_bus(interface, channel, bitrate, warn, **options)


def open_config_bus(config: CanConfig, warn: Callable[[str], None] = _stderr) -> can.BusABC:
    """``open_bus`` with a ``CanConfig``'s interface, channel, bitrate and options."""
    return open_bus(config.interface, config.channel, config.bitrate, warn, **dict(config.options))


def drain(bus: can.BusABC, limit: int) -> list[can.Message]:
    """Every frame waiting on ``bus`` (at most ``limit``), without waiting: in one batch.

    A ``virtual`` bus with no filters hands over its queue directly (python-can's
    ``recv`` reads the clock twice and checks the filters for every frame), a bus with
    a ``recv_batch`` (``links.can.udp_bus``) and no filters reads its own batch; any
    other bus is read with ``recv(timeout=0)`` until it has nothing more.
    """
    batch = getattr(bus, "recv_batch", None)
    if batch is not None and not bus.filters:
        return batch(limit)
    q = getattr(bus, "queue", None)
    out: list[can.Message] = []
    if isinstance(q, queue.Queue) and not bus.filters and isinstance(bus, VirtualBus):
        if not bus._open:  # what python-can's own recv refuses
            raise can.CanOperationError("Cannot operate on a closed bus")
        get = q.get_nowait
        try:
            while len(out) < limit:
                out.append(get())
        except queue.Empty:
            pass
        return out
    recv = bus.recv
    while len(out) < limit:
        msg = recv(timeout=0.0)
        if msg is None:
            break
        out.append(msg)
    return out
