"""The fault relay itself, on loopback (no namespaces): the faults it claims are the ones it makes.

An echo server behind the relay sends every message back, so each round trip crosses the
relay twice (two one-way delays).
"""

from __future__ import annotations

import socket
import struct
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from deploy_stack import Relay

pytestmark = pytest.mark.integration

MESSAGE = struct.Struct("<Id")  # index, send time


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Echo:
    """TCP and UDP echo on one port, in threads."""

    def __init__(self) -> None:
        self.port = _free_port(socket.SOCK_STREAM)
        self.tcp = socket.create_server(("127.0.0.1", self.port))
        self.udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.udp.bind(("127.0.0.1", self.port))
        threading.Thread(target=self._serve_tcp, daemon=True).start()
        threading.Thread(target=self._serve_udp, daemon=True).start()

    def _serve_tcp(self) -> None:
        while True:
            try:
                connection, _ = self.tcp.accept()
            except OSError:
                return
            threading.Thread(target=self._echo, args=(connection,), daemon=True).start()

    @staticmethod
    def _echo(connection: socket.socket) -> None:
        with connection:
            while data := connection.recv(65536):
                connection.sendall(data)

    def _serve_udp(self) -> None:
        while True:
            try:
                data, address = self.udp.recvfrom(65536)
            except OSError:
                return
            self.udp.sendto(data, address)

    def close(self) -> None:
        self.tcp.close()
        self.udp.close()


@pytest.fixture
def relay_to_echo(tmp_path: Path) -> Iterator:
    echo = Echo()
    relays: list[Relay] = []

    def start(**profile: float) -> tuple[Relay, int]:
        port = _free_port(socket.SOCK_STREAM)
        forward = f"127.0.0.1:{port}=127.0.0.1:{echo.port}"
        relay = Relay(["--tcp", forward, "--udp", forward], {"seed": 7, **profile}, tmp_path / f"relay{len(relays)}.log")
        relays.append(relay)
        return relay, port

    yield start
    for relay in relays:
        relay.stop()
    echo.close()


def tcp_round_trips(port: int, count: int, period: float, during=None) -> list[tuple[int, float]]:
    """Send ``count`` messages every ``period`` s; (index, round trip) of each echo, in arrival order."""
    with socket.create_connection(("127.0.0.1", port)) as connection:
        connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        echoes: list[tuple[int, float]] = []

        def receive() -> None:
            buffer = b""
            while len(echoes) < count:
                data = connection.recv(65536)
                if not data:
                    return
                buffer += data
                while len(buffer) >= MESSAGE.size:
                    index, sent = MESSAGE.unpack_from(buffer)
                    buffer = buffer[MESSAGE.size:]
                    echoes.append((index, time.monotonic() - sent))

        receiver = threading.Thread(target=receive)
        receiver.start()
        for index in range(count):
            if during is not None:
                during(index)
            connection.sendall(MESSAGE.pack(index, time.monotonic()))
            time.sleep(period)
        receiver.join(timeout=10.0)
        return echoes


def test_tcp_delay_and_jitter_bound_each_way_and_keep_the_order(relay_to_echo):
    relay, port = relay_to_echo(delay=0.05, jitter=0.02)
    echoes = tcp_round_trips(port, 60, 0.01)
    assert [index for index, _ in echoes] == list(range(60))
    round_trips = [rtt for _, rtt in echoes]
    # Two crossings of at least 30 ms each: never faster (a loaded machine only adds to it).
    assert 0.06 <= min(round_trips)
    stats = relay.stop()
    # Each way the relay held every chunk 30..70 ms: its own median says so. (Its maximum, and the
    # round trips', also count how late a loaded machine ran the relay and the echo: not asserted.)
    for name, direction in stats.items():
        if name.startswith("tcp"):
            assert direction["lost"] == 0 and 30 <= direction["delay_ms"]["p50"] <= 70, (name, direction)
    print(f"\nround trips {min(round_trips) * 1e3:.0f}..{max(round_trips) * 1e3:.0f} ms")


def test_tcp_loss_is_a_retransmission_that_holds_back_what_follows(relay_to_echo):
    relay, port = relay_to_echo(delay=0.01, loss=0.2, retransmit=0.2)
    echoes = tcp_round_trips(port, 60, 0.01)
    assert [index for index, _ in echoes] == list(range(60))  # nothing lost, nothing reordered
    assert max(rtt for _, rtt in echoes) > 0.2  # at least one message waited for a retransmission
    stats = relay.stop()
    lost = sum(s["lost"] for name, s in stats.items() if name.startswith("tcp"))
    units = sum(s["units"] for name, s in stats.items() if name.startswith("tcp"))
    assert 0.05 < lost / units < 0.4


def test_a_partition_holds_everything_until_it_heals_and_a_stall_heals_itself(relay_to_echo):
    relay, port = relay_to_echo()
    times: dict[str, float] = {}

    def faults(index: int) -> None:
        if index == 10:
            times["partition"] = relay.command("partition")["t"]
        elif index == 30:
            times["heal"] = relay.command("heal")["t"]
        elif index == 40:
            times["stall"] = relay.command("stall 0.3")["t"]

    echoes = tcp_round_trips(port, 50, 0.02, during=faults)
    assert [index for index, _ in echoes] == list(range(50))  # TCP: held, then delivered, in order
    held = [rtt for index, rtt in echoes if 10 <= index < 30]
    assert max(held) >= times["heal"] - times["partition"] - 0.05  # the first waited for the heal
    stalled = [rtt for index, rtt in echoes if 40 <= index < 50]
    assert 0.25 < max(stalled) < 0.5


def test_udp_datagrams_are_lost_at_the_given_rate_and_delayed(relay_to_echo):
    relay, port = relay_to_echo(delay=0.02, jitter=0.01, loss=0.1)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.settimeout(0.5)
        count, echoes = 400, []

        def receive() -> None:
            try:
                while True:
                    index, sent = MESSAGE.unpack(s.recv(64))
                    echoes.append((index, time.monotonic() - sent))
            except TimeoutError:
                pass

        receiver = threading.Thread(target=receive)
        receiver.start()
        for index in range(count):
            s.sendto(MESSAGE.pack(index, time.monotonic()), ("127.0.0.1", port))
            time.sleep(0.002)
        receiver.join()
    # Each round trip crosses twice: ~19 % of them are lost.
    assert 0.1 < 1 - len(echoes) / count < 0.3
    # Two crossings of at least 10 ms each; the relay's own median says 10..30 ms each way (the
    # round trips' maximum also counts how late a loaded machine ran relay and echo: not asserted).
    assert all(0.02 <= rtt for _, rtt in echoes)
    assert [index for index, _ in echoes] == sorted(index for index, _ in echoes)
    relay.command("partition")
    s2 = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s2.settimeout(0.3)
    s2.sendto(MESSAGE.pack(0, time.monotonic()), ("127.0.0.1", port))
    with pytest.raises(TimeoutError):
        s2.recv(64)
    s2.close()
    stats = relay.stop()
    for name, direction in stats.items():
        if name.startswith("udp") and direction["forwarded"]:
            assert 10 <= direction["delay_ms"]["p50"] <= 30, (name, direction)
