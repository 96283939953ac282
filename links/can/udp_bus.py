"""python-can's ``udp_multicast`` wire, read in batches and without our own frames.

The wire is python-can's (``can.interfaces.udp_multicast``): one UDP datagram a frame to
a multicast group and port, the frame a msgpack map of the ``can.Message`` fields
(python-can's ``pack_message``), the receive time the kernel's (SO_TIMESTAMPNS); any
python-can ``udp_multicast`` peer reads what this bus sends and the other way round.

What differs is the cost. python-can's bus sends from the socket it receives on, so
every frame it sends comes back to it, and it reads a frame with a ``select``, a
``recvmsg``, a msgpack unpack and a checked ``can.Message`` (about 18 us a frame here).
This bus sends from a socket of its own (an ephemeral port) and drops a datagram that
came from that port with the very bytes it sent before unpacking it (SocketCAN's
default: one's own frames are not received); it reads with non-blocking ``recvmsg``
calls until the socket is empty (``recv_batch``, what ``links.can.bus.drain`` takes),
with no ``select`` unless asked to wait.
"""

from __future__ import annotations

import select
import socket
import struct
import time
from typing import Any

import can
import msgpack
from can.interfaces.udp_multicast.utils import pack_message

SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
_TIMESPEC = struct.Struct("@ll")
_MAX_DATAGRAM = 4096  # python-can's receive buffer
_KEEP = 256  # datagrams sent and not yet seen back; older ones are forgotten


class UdpMulticastBus(can.BusABC):
    """A bus on python-can's ``udp_multicast`` wire (see the module docstring): channel a
    multicast group (IPv4 in 224.0.0.0/4 or IPv6 in ff00::/8), ``port`` and ``hop_limit``
    as python-can's; ``fd=False`` drops CAN FD frames received and refuses to send one."""

    def __init__(
        self,
        channel: str,
        port: int = 43113,
        hop_limit: int = 1,
        receive_own_messages: bool = False,
        fd: bool = True,
        **kwargs: Any,
    ) -> None:
        if receive_own_messages:
            raise can.CanInterfaceNotImplementedError(
                "receiving own messages is not implemented (as python-can's udp_multicast)"
            )
        super().__init__(channel, **kwargs)
        self.channel_info = f"udp_multicast {channel}:{port}"
        self._fd = fd
        self._dest = (channel, port)
        try:
            family = socket.getaddrinfo(channel, port, type=socket.SOCK_DGRAM)[0][0]
        except OSError as exc:
            raise can.CanInitializationError(f"not a multicast group: {channel!r}") from exc
        self._rx = self._tx = None
        try:
            self._rx = _receiver(family, channel, port)
            self._tx = _sender(family, hop_limit)
        except OSError as exc:
            self._close_sockets()
            raise can.CanInitializationError(
                f"could not open the multicast group {channel}:{port}: {exc}"
            ) from exc
        self._tx_port = self._tx.getsockname()[1]
        self._anc = socket.CMSG_SPACE(_TIMESPEC.size)
        self._sent: dict[bytes, int] = {}  # datagrams sent, not yet seen back
        self._timeout: float | None = None
        self._open = True

    # ---- sending --------------------------------------------------------------------

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Send ``msg`` to the group (blocking at most ``timeout`` s)."""
        if msg.is_fd and not self._fd:
            raise can.CanOperationError("cannot send FD message over bus with CAN FD disabled")
        data = pack_message(msg)
        if timeout != self._timeout:
            self._timeout = timeout
            self._tx.settimeout(timeout)
        try:
            n = self._tx.sendto(data, self._dest)
        except TimeoutError:
            raise can.CanTimeoutError() from None
        except OSError as exc:
            raise can.CanOperationError(f"failed to send via socket: {exc}") from exc
        if n < len(data):
            raise can.CanTimeoutError()
        sent = self._sent
        sent[data] = sent.pop(data, 0) + 1
        if len(sent) > _KEEP:
            del sent[next(iter(sent))]

    # ---- receiving ------------------------------------------------------------------

    def _own(self, data: bytes, sender: tuple) -> bool:
        """True (once per datagram sent) for our own datagram handed back by the group."""
        if sender[1] != self._tx_port:
            return False
        n = self._sent.get(data)
        if n is None:
            return False
        if n == 1:
            del self._sent[data]
        else:
            self._sent[data] = n - 1
        return True

    def _read(self) -> can.Message | None | bool:
        """One datagram waiting, without waiting: its message, None for one dropped (our
        own, or CAN FD on a bus without), False when nothing is waiting."""
        try:
            data, anc, _flags, sender = self._rx.recvmsg(
                _MAX_DATAGRAM, self._anc, socket.MSG_DONTWAIT
            )
        except BlockingIOError:
            return False
        except OSError as exc:
            raise can.CanOperationError(f"failed to read the IP/UDP socket: {exc}") from exc
        if self._own(data, sender):
            return None
        stamp = None
        for level, kind, raw in anc:
            if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS:
                sec, nsec = _TIMESPEC.unpack(raw)
                stamp = sec + nsec * 1e-9
        try:
            fields = msgpack.unpackb(data, raw=False)
            fields["timestamp"] = time.time() if stamp is None else stamp
            msg = can.Message(check=True, **fields)
        except Exception as exc:  # noqa: BLE001 - as python-can: any bad datagram
            raise can.CanOperationError("could not unpack received message") from exc
        if msg.is_fd and not self._fd:
            return None
        return msg

    def recv_batch(self, limit: int) -> list[can.Message]:
        """Every frame waiting (at most ``limit``), without waiting, our own left out."""
        if not self._open:
            raise can.CanOperationError("Cannot operate on a closed bus")
        out: list[can.Message] = []
        read = self._read
        while len(out) < limit:
            m = read()
            if m is False:
                break
            if m is not None:
                out.append(m)
        return out

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            m = self._read()
            if m is not None and m is not False:
                return m, False
            if m is None:
                continue  # dropped one; look again at once
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0.0:
                return None, False
            try:
                ready, _, _ = select.select([self._rx], [], [], left)
            except OSError as exc:
                raise can.CanOperationError(f"failed to wait for IP/UDP socket: {exc}") from exc
            if not ready:
                return None, False

    def fileno(self) -> int:
        """The receiving socket's file descriptor (-1 once shut down)."""
        return self._rx.fileno() if self._rx is not None else -1

    def _close_sockets(self) -> None:
        for s in (self._rx, self._tx):
            if s is not None:
                try:
                    s.close()
                except OSError:
                    pass

    def shutdown(self) -> None:
        """Close both sockets."""
        if not self._open:
            return
        self._open = False
        super().shutdown()
        self._close_sockets()


def _receiver(family: socket.AddressFamily, group: str, port: int) -> socket.socket:
    """A socket bound to ``port`` in ``group``, as python-can's (shared by every listener
    on the machine, the kernel's receive time on each datagram)."""
    sock = socket.socket(family, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if hasattr(socket, "SO_REUSEPORT"):
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        try:
            sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        except OSError:
            pass  # no kernel stamps here: the time of reading instead
        sock.bind(("", port))
        group_bin = socket.inet_pton(family, group)
        if family == socket.AF_INET:
            req = group_bin + struct.pack("@I", socket.INADDR_ANY)
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, req)
        else:
            req = group_bin + struct.pack("@I", 0)
            sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_JOIN_GROUP, req)
    except OSError:
        sock.close()
        raise
    return sock


def _sender(family: socket.AddressFamily, hop_limit: int) -> socket.socket:
    """The socket frames go out from: an ephemeral port of its own, the hop limit set,
    multicast looped back to this machine's listeners (the other processes' buses)."""
    sock = socket.socket(family, socket.SOCK_DGRAM)
    try:
        hops = struct.pack("@I", hop_limit)
        if family == socket.AF_INET:
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, hops)
        else:
            sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_MULTICAST_HOPS, hops)
        sock.bind(("", 0))
    except OSError:
        sock.close()
        raise
    return sock
