import socket
import time

import pytest

from rtod_emu.models import LoopbackUdpPort, UdpBindError

TIMEOUT = 2.0


def _can_bind(ip):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind((ip, 0))
        return True
    except OSError:
        return False
    finally:
        s.close()


if not _can_bind("127.0.0.1"):
    pytest.skip("loopback UDP cannot be bound at all", allow_module_level=True)
ROBOT_IP = "127.0.0.2" if _can_bind("127.0.0.2") else "127.0.0.1"
HOST_VIRT = ("192.168.4.2", 8889)


@pytest.fixture
def pair():
    host = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    host.bind(("127.0.0.1", 0))
    host.settimeout(TIMEOUT)
    port = LoopbackUdpPort(bind=(ROBOT_IP, 0), peers={HOST_VIRT: host.getsockname()})
    yield host, port
    port.close()
    host.close()


def poll_until(port, n, timeout=TIMEOUT):
    deadline = time.monotonic() + timeout
    got = []
    while len(got) < n and time.monotonic() < deadline:
        got += port.poll()
        if len(got) < n:
            time.sleep(0.001)
    return got


def test_send_maps_virtual_host_to_real(pair):
    host, port = pair
    assert port.send(b"\x52\x54\x01hello", HOST_VIRT)
    data, src = host.recvfrom(2048)
    assert data == b"\x52\x54\x01hello"
    assert src == port.address
    assert port.sent == 1


def test_poll_maps_real_host_back_to_virtual(pair):
    host, port = pair
    assert port.poll() == []                     # non-blocking when empty
    host.sendto(b"spike", port.address)
    host.sendto(b"spike2", port.address)
    got = poll_until(port, 2)
    assert got == [(b"spike", HOST_VIRT), (b"spike2", HOST_VIRT)]
    assert port.foreign == 0 and port.received == 2


def test_foreign_source_keeps_real_address(pair):
    _, port = pair
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        other.bind(("127.0.0.1", 0))
        other.sendto(b"intruder", port.address)
        got = poll_until(port, 1)
        assert got == [(b"intruder", other.getsockname())]
        assert port.foreign == 1
    finally:
        other.close()


def test_unroutable_destination_not_sent(pair):
    _, port = pair
    assert port.send(b"x", ("10.11.12.13", 9)) is False
    assert port.unroutable == 1 and port.sent == 0


def test_send_to_closed_port_is_not_an_exception(pair):
    host, port = pair
    dead = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    dead.bind(("127.0.0.1", 0))
    addr = dead.getsockname()
    dead.close()
    port.send(b"x", addr)              # nobody listens: ICMP unreachable later
    port.send(b"y", addr)
    assert poll_until(port, 1, timeout=0.1) == []


def test_bind_unavailable_address_clear_error():
    with pytest.raises(UdpBindError) as ei:
        LoopbackUdpPort(bind=("192.0.2.77", 8888))   # TEST-NET-1, never local
    msg = str(ei.value)
    assert "192.0.2.77" in msg and "127.0.0.1" in msg


def test_bind_port_in_use_clear_error(pair):
    _, port = pair
    with pytest.raises(UdpBindError) as ei:
        LoopbackUdpPort(bind=port.address)
    assert "in use" in str(ei.value)


def test_peer_mapping_must_be_one_to_one():
    with pytest.raises(ValueError):
        LoopbackUdpPort(bind=("127.0.0.1", 0), peers={("192.168.4.2", 1): ("127.0.0.1", 5),
                                                      ("192.168.4.3", 1): ("127.0.0.1", 5)})
