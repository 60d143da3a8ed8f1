"""Real UDP socket for the emulated HUZZAH32's WiFiUDP in real-time runs.

The firmware believes it is 192.168.4.1 on its own access point and talks to
the PC at 192.168.4.2:8889.  On one machine the emulated robot binds a loopback
address (default 127.0.0.2:8888) and the host process another (127.0.0.1:8889).
The translation between the robot's view and real addresses is explicit:
``peers = {virtual (ip, port): real (ip, port)}``.

* ``send(payload, dst)``: ``dst`` is what the firmware passed to
  ``beginPacket``; it is mapped through ``peers``.  A destination that is
  neither mapped nor a loopback address is not sent (it could leave the
  machine) and is counted in ``unroutable``.
* ``poll()``: drains the socket without blocking; a datagram from a mapped real
  address is reported with its virtual address (so the firmware's "accept only
  from the configured host" check sees 192.168.4.2:8889), any other source is
  reported with its real address (a foreign source, as on the bench).
"""
from __future__ import annotations

import errno
import ipaddress
import socket

__all__ = ["LoopbackUdpPort", "UdpBindError", "DEFAULT_PEERS"]

Endpoint = tuple[str, int]

DEFAULT_PEERS: dict[Endpoint, Endpoint] = {("192.168.4.2", 8889): ("127.0.0.1", 8889)}


class UdpBindError(OSError):
    """The loopback address/port could not be bound (message says why and what to try)."""


def _is_loopback(ip: str) -> bool:
    try:
        return ipaddress.ip_address(ip).is_loopback
    except ValueError:
        return False


class LoopbackUdpPort:
    def __init__(self, bind: Endpoint = ("127.0.0.2", 8888),
                 peers: dict[Endpoint, Endpoint] | None = None,
                 max_datagram: int = 65535):
        self.peers: dict[Endpoint, Endpoint] = dict(DEFAULT_PEERS if peers is None else peers)
        self._reverse: dict[Endpoint, Endpoint] = {}
        for virt, real in self.peers.items():
            real = (str(real[0]), int(real[1]))
            if real in self._reverse:
                raise ValueError(f"two virtual peers map to the same real address {real}")
            self._reverse[real] = (str(virt[0]), int(virt[1]))
        self.max_datagram = max_datagram
        self.sent = 0
        self.received = 0
        self.foreign = 0
        self.unroutable = 0
        self.send_errors = 0
        ip, port = bind
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind((ip, int(port)))
        except OSError as e:
            self._sock.close()
            if e.errno == errno.EADDRNOTAVAIL:
                hint = (f"{ip} is not an address of this machine (on macOS/BSD only 127.0.0.1 "
                        f"exists unless aliased: `sudo ifconfig lo0 alias {ip}`); use "
                        f"bind=('127.0.0.1', <another port>, e.g. 8890) and point the host at it")
            elif e.errno == errno.EADDRINUSE:
                hint = (f"port {port} is already in use on {ip} (another rig or host still "
                        f"running?); stop it or choose another port")
            else:
                hint = "try bind=('127.0.0.1', <a free port>)"
            raise UdpBindError(e.errno, f"cannot bind UDP {ip}:{port}: {e.strerror}; {hint}") from e
        self._sock.setblocking(False)

    @property
    def address(self) -> Endpoint:
        """The real bound (ip, port) (useful with port 0)."""
        return self._sock.getsockname()

    def fileno(self) -> int:
        return self._sock.fileno()

    def map_dst(self, dst: Endpoint) -> Endpoint | None:
        dst = (str(dst[0]), int(dst[1]))
        if dst in self.peers:
            return self.peers[dst]
        if _is_loopback(dst[0]):
            return dst
        return None

    def send(self, payload: bytes, dst: Endpoint) -> bool:
        """Send to the firmware's destination ``dst`` (virtual); False if not sent."""
        real = self.map_dst(dst)
        if real is None:
            self.unroutable += 1
            return False
        try:
            self._sock.sendto(bytes(payload), real)
        except (BlockingIOError, ConnectionRefusedError, OSError):
            # UDP semantics: a failed send is a lost datagram, never an exception
            self.send_errors += 1
            return False
        self.sent += 1
        return True

    def poll(self) -> list[tuple[bytes, Endpoint]]:
        """All datagrams waiting now (non-blocking), as (payload, source)."""
        out = []
        while True:
            try:
                data, src = self._sock.recvfrom(self.max_datagram)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:
                # ICMP port-unreachable from an earlier send (Linux reports it here)
                continue
            src = (src[0], src[1])
            self.received += 1
            virt = self._reverse.get(src)
            if virt is None:
                self.foreign += 1
                out.append((data, src))
            else:
                out.append((data, virt))
        return out

    def close(self) -> None:
        self._sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
