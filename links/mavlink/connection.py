"""One MAVLink byte stream opened from a pymavlink URL, reopened when it drops.

pymavlink's connection classes open the port (so URLs behave exactly as in MAVProxy);
the byte-level reads and writes are done here on the socket or serial port they hold,
because pymavlink's own handling of a stream that ends is uneven: ``tcpin`` never sees
an EOF, ``tcp`` blocks while it reconnects, and serial prints and reopens at once.
Here a dropped stream is closed, counted, and retried every ``retry_interval_s``
without ever blocking the caller for long.
"""

from __future__ import annotations

import errno
import select
import socket
import time
from collections.abc import Callable

from links.errors import UserError
from links.mavlink.urls import LinkUrl, parse_url
from links.mavlink.wire import mavutil

_RECV_CHUNK = 65536
_HAVE_POLL = hasattr(select, "poll")  # not on Windows: there every read is tried
_TX_BUFFER_MAX = 1 << 20  # bytes kept for a slow stream reader before frames are dropped


def _serial_exception() -> type[Exception]:
    try:
        import serial
    except ImportError as exc:  # pragma: no cover - pyserial is a dependency
        raise UserError("serial links need the pyserial package (pip install pyserial)") from exc
    return serial.SerialException


class Connection:
    """A non-blocking MAVLink transport for one URL (see ``links.mavlink.urls``).

    ``read()`` returns the bytes waiting (b"" if none), ``write(buf)`` sends or buffers a
    whole frame and returns False when it was dropped (no peer). ``service(now)`` retries
    a dropped stream; ``read`` and ``write`` call it themselves.
    """

    def __init__(
        self,
        url: str | LinkUrl,
        *,
        retry_interval_s: float = 0.5,
        clock: Callable[[], float] = time.monotonic,
        on_event: Callable[[str], None] | None = None,
        role: str = "flight controller link",
    ) -> None:
        self.role = role
        self.url = url if isinstance(url, LinkUrl) else parse_url(url, role)
        self.retry_interval_s = retry_interval_s
        self._clock = clock
        self._on_event = on_event
        self.reconnects = 0
        self.disconnects = 0
        self.tx_dropped = 0
        self._ever_connected = False
        self._next_retry = 0.0
        self._txbuf = bytearray()
        self._conn = None  # the pymavlink mavfile
        self._sock: socket.socket | None = None  # tcp/tcpin stream socket
        self._poll_sock: socket.socket | None = None  # the socket ``_poller`` watches
        self._poller = None
        self._serial = None
        self._last_error = ""
        self._udp_peer: tuple | None = None  # udpin: the one address we answer
        self.last_source: tuple | None = None  # udp: where the last datagram came from
        self._open_first()

    # -- opening ---------------------------------------------------------------------------

    def _open_first(self) -> None:
        u = self.url
        try:
            if u.kind == "serial":
                self._open_serial()
                if self._serial is None:
                    raise UserError(
                        f"{self.role} {u.text!r}: cannot open serial device "
                        f"{u.device!r} ({self._last_error}); expected a connected board "
                        "or pseudo-terminal path"
                    )
            elif u.kind == "tcp":
                if not self._connect_tcp():
                    raise UserError(
                        f"{self.role} {u.text!r}: nothing accepts TCP connections "
                        f"at {u.host}:{u.port} ({self._last_error}); expected a listening peer "
                        "(or use tcpin: to listen)"
                    )
            else:
                self._conn = mavutil.mavlink_connection(u.text, retries=0)
                if u.kind == "tcpin":
                    self._conn.listen.setblocking(False)
        except OSError as exc:
            where = f"{u.host}:{u.port}" if u.kind != "serial" else u.device
            if exc.errno == errno.EADDRINUSE:
                problem = "the port is busy (another simulator or program is using it)"
            elif exc.errno == errno.EADDRNOTAVAIL:
                problem = "the address is not one of this machine's"
            else:
                problem = str(exc)
            raise UserError(
                f"{self.role} {u.text!r}: cannot open {where}: {problem}; "
                "expected a free port or another URL"
            ) from None
        except socket.gaierror as exc:  # pragma: no cover - subclass of OSError on 3.11
            raise UserError(f"{self.role} {u.text!r}: {exc}") from None

    def _connect_tcp(self) -> bool:
        u = self.url
        try:
            s = socket.create_connection((u.host, u.port), timeout=1.0)
        except OSError as exc:
            self._last_error = exc.strerror or str(exc)
            return False
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        s.setblocking(False)
        self._sock = s
        self._stream_up()
        return True

    def _open_serial(self) -> None:
        serial_exc = _serial_exception()
        u = self.url
        try:
            self._conn = mavutil.mavserial(u.device, baud=u.baud)
        except (serial_exc, OSError, ValueError) as exc:
            self._last_error = str(exc)
            self._conn = None
            self._serial = None
            return
        self._serial = self._conn.port
        self._stream_up()

    def _stream_up(self) -> None:
        if self._ever_connected:
            self.reconnects += 1
            self._event(f"link {self.url.text}: peer connected again (reconnect {self.reconnects})")
        self._ever_connected = True
        self._txbuf.clear()

    def _stream_down(self, why: str) -> None:
        self.disconnects += 1
        self._event(f"link {self.url.text}: stream lost ({why})")
        self._txbuf.clear()
        if self._sock is not None:
            try:
                self._sock.close()
            except OSError:
                pass
            self._sock = None
            if self.url.kind == "tcpin" and self._conn is not None:
                self._conn.port = None
                self._conn.fd = self._conn.listen.fileno()
        if self._serial is not None:
            try:
                self._serial.close()
            except Exception:  # noqa: BLE001 - a vanished device may fail to close
                pass
            self._serial = None
            self._conn = None
        self._next_retry = self._clock() + self.retry_interval_s

    def _event(self, text: str) -> None:
        if self._on_event is not None:
            self._on_event(text)

    # -- state -------------------------------------------------------------------------------

    @property
    def connected(self) -> bool:
        """A stream has a peer (tcp/tcpin/serial); UDP counts as up once a peer is known."""
        k = self.url.kind
        if k in ("tcp", "tcpin"):
            return self._sock is not None
        if k == "serial":
            return self._serial is not None
        if k == "udpin":
            return self._udp_peer is not None
        return True

    @property
    def is_datagram(self) -> bool:
        """UDP: every read is one whole datagram, frames never span two."""
        return self.url.kind in ("udpin", "udpout")

    @property
    def udp_peer(self) -> tuple | None:
        """udpin: the address frames go to (the last one a verified frame came from)."""
        return self._udp_peer

    def adopt_peer(self, addr: tuple) -> bool:
        """udpin: send to ``addr`` from now on. A new address after the first is a new
        peer, counted and reported like a TCP reconnect; True if it was new."""
        if self.url.kind != "udpin" or addr == self._udp_peer:
            return False
        old = self._udp_peer
        self._udp_peer = addr
        self._ever_connected = True
        if old is not None:
            self.reconnects += 1
            self._event(
                f"link {self.url.text}: a new peer at {addr[0]}:{addr[1]} (was "
                f"{old[0]}:{old[1]}): taken over (reconnect {self.reconnects})"
            )
        return True

    @property
    def local_port(self) -> int:
        """The bound port of a listening link (useful with port 0)."""
        if self.url.kind == "tcpin":
            return self._conn.listen.getsockname()[1]
        if self.url.kind == "udpin":
            return self._conn.port.getsockname()[1]
        return self.url.port

    def fileno(self) -> int | None:
        """What to select() on for readability, or None while a stream is down."""
        k = self.url.kind
        if k in ("tcp", "tcpin"):
            if self._sock is not None:
                return self._sock.fileno()
            return self._conn.listen.fileno() if k == "tcpin" else None
        if k == "serial":
            return self._serial.fileno() if self._serial is not None else None
        return self._conn.port.fileno()

    def service(self, now: float | None = None) -> None:
        """Accept a waiting client, or retry a dropped stream once its interval is up."""
        k = self.url.kind
        if k == "tcpin" and self._sock is None:
            try:
                s, _addr = self._conn.listen.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            s.setblocking(False)
            self._sock = s
            self._conn.port = s
            self._conn.fd = s.fileno()
            self._stream_up()
            return
        if k in ("tcp", "serial") and not self.connected:
            now = self._clock() if now is None else now
            if now < self._next_retry:
                return
            self._next_retry = now + self.retry_interval_s
            if k == "tcp":
                self._connect_tcp()
            else:
                self._open_serial()

    def readable(self) -> bool:
        """False only when a connected TCP stream has nothing to read now: a cheap check
        (one poll) before a read that would find nothing. Anything else (a stream down, a
        listening socket, UDP, serial) is True: the read itself finds out."""
        sock = self._sock
        if sock is None or not _HAVE_POLL:
            return True
        if self._poll_sock is not sock:
            self._poller = select.poll()
            self._poller.register(sock, select.POLLIN)
            self._poll_sock = sock
        try:
            return bool(self._poller.poll(0))
        except OSError:
            return True

    def wait(self, timeout_s: float) -> bool:
        """Block up to ``timeout_s`` until there is something to read; True if there is."""
        fd = self.fileno()
        if fd is None:
            if timeout_s > 0:
                time.sleep(min(timeout_s, self.retry_interval_s))
            return False
        if self._txbuf:
            self._flush_tx()
        try:
            r, _w, _x = select.select([fd], [], [], max(timeout_s, 0.0))
        except (OSError, ValueError):
            return False
        return bool(r)

    # -- I/O ---------------------------------------------------------------------------------

    def read(self) -> bytes:
        """All bytes waiting now (b"" if none). Never raises for a dropped peer."""
        k = self.url.kind
        if k in ("tcp", "tcpin"):
            if self._sock is None:
                self.service()
                if self._sock is None:
                    return b""
            try:
                data = self._sock.recv(_RECV_CHUNK)
            except (BlockingIOError, InterruptedError):
                return b""
            except OSError as exc:
                self._stream_down(exc.strerror or str(exc))
                return b""
            if not data:
                self._stream_down("closed by peer")
            return data
        if k == "serial":
            if self._serial is None:
                self.service()
                if self._serial is None:
                    return b""
            try:
                return self._serial.read(_RECV_CHUNK)
            except Exception as exc:  # noqa: BLE001 - SerialException or OSError: device gone
                self._stream_down(str(exc))
                return b""
        try:
            data, addr = self._conn.port.recvfrom(_RECV_CHUNK)
        except OSError:  # EAGAIN, or ECONNREFUSED from a peer port that closed
            return b""
        self.last_source = addr
        if k == "udpin" and self._udp_peer is None:
            self.adopt_peer(addr)
        return data

    def write(self, buf: bytes) -> bool:
        """Send one whole frame; False if it was dropped (no peer, or the peer is not reading)."""
        k = self.url.kind
        if k in ("tcp", "tcpin"):
            if self._sock is None:
                self.service()
                if self._sock is None:
                    self.tx_dropped += 1
                    return False
            if self._txbuf:
                if len(self._txbuf) + len(buf) > _TX_BUFFER_MAX:
                    self.tx_dropped += 1
                    return False
                self._txbuf += buf
                return self._flush_tx()
            try:
                n = self._sock.send(buf)
            except (BlockingIOError, InterruptedError):
                n = 0
            except OSError as exc:
                self._stream_down(exc.strerror or str(exc))
                self.tx_dropped += 1
                return False
            if n < len(buf):
                self._txbuf += buf[n:]
            return True
        if k == "serial":
            if self._serial is None:
                self.service()
                if self._serial is None:
                    self.tx_dropped += 1
                    return False
            try:
                self._serial.write(buf)
            except Exception as exc:  # noqa: BLE001 - device gone
                self._stream_down(str(exc))
                self.tx_dropped += 1
                return False
            return True
        if k == "udpin":
            if self._udp_peer is None:
                self.tx_dropped += 1
                return False
            try:
                self._conn.port.sendto(buf, self._udp_peer)
            except OSError:
                self.tx_dropped += 1
                return False
            return True
        self._conn.write(buf)
        return True

    def _flush_tx(self) -> bool:
        try:
            n = self._sock.send(self._txbuf)
        except (BlockingIOError, InterruptedError):
            return True
        except OSError as exc:
            self._stream_down(exc.strerror or str(exc))
            return False
        del self._txbuf[:n]
        return True

    def close(self) -> None:
        """Close the port and any listening socket."""
        if self._sock is not None:
            try:
                self._sock.close()
            except OSError:
                pass
            self._sock = None
        if self._serial is not None:
            try:
                self._serial.close()
            except Exception:  # noqa: BLE001
                pass
            self._serial = None
        if self._conn is not None and self.url.kind != "serial":
            try:
                if self.url.kind == "tcpin":
                    self._conn.listen.close()
                else:
                    self._conn.port.close()
            except OSError:
                pass
        self._conn = None
