"""A fault-injecting relay: the "network" between two hosts in the deployment tests.

The kernel here has no ``tc netem``, so faults are made in user space: every byte or datagram
between the operator's host and the robot's host passes through this relay, which holds it back
(delay, jitter), loses it, or stops forwarding altogether (stalls, partitions).

- **TCP** (Zenoh's ``tcp``/``tls`` links): each direction of a connection is a stream of chunks.
  A chunk is released ``delay ± jitter`` (uniform) after it was read, never before the chunk
  ahead of it (TCP keeps order). A *lost* chunk stands for a lost segment that TCP retransmits:
  it is released ``retransmit`` s later (default 200 ms, Linux's minimum retransmission
  timeout), and everything behind it waits: head-of-line blocking, as on a real lossy link.
- **UDP** (Zenoh's ``udp`` and ``quic`` links): each datagram is dropped with probability
  ``loss``, otherwise released ``delay ± jitter`` later, in order. Each client address gets its
  own upstream socket, like a NAT.
- **Partition**: nothing moves in either direction. The TCP relay stops reading, so senders see
  their socket buffers fill as on a real partitioned link, and data written before the heal is
  delivered after it (TCP retransmits); closes are only seen after the heal. UDP datagrams are
  dropped. A **stall** is a partition that heals itself after a given time.

Run it as a process (inside a network namespace)::

    python fault_relay.py --tcp 10.0.1.1:7447=10.0.2.2:7447 --udp 10.0.1.1:7447=10.0.2.2:7447 \\
        --delay 0.05 --jitter 0.02 --loss 0.05 --seed 1

It prints ``{"ready": ...}`` once listening, then reads commands on stdin, one per line, and
answers each with one JSON line carrying the relay's ``time.monotonic()`` (the same clock in
every network namespace of a machine):

    partition | heal | stall SECONDS | set delay=0.05 jitter=0.02 loss=0.05 retransmit=0.2 | stats | quit
"""

from __future__ import annotations

import argparse
import asyncio
import json
import random
import sys
import time
from collections import deque
from dataclasses import asdict, dataclass, field


@dataclass
class FaultProfile:
    """What the network does to traffic; changed at run time by ``set``."""

    delay: float = 0.0  # s, one way
    jitter: float = 0.0  # s: the delay is uniform in [delay - jitter, delay + jitter]
    loss: float = 0.0  # probability per TCP chunk (retransmitted) or UDP datagram (dropped)
    retransmit: float = 0.2  # s added to a lost TCP chunk

    def one_way(self, rng: random.Random) -> float:
        return max(0.0, self.delay + rng.uniform(-self.jitter, self.jitter))


@dataclass
class DirectionStats:
    """Counters of one direction of one relay (``up``: client → target, ``down``: back)."""

    units: int = 0  # chunks or datagrams that arrived
    forwarded: int = 0
    lost: int = 0  # TCP: retransmitted chunks; UDP: dropped datagrams
    partitioned: int = 0  # UDP datagrams dropped by a partition
    bytes: int = 0
    delays: deque[float] = field(default_factory=lambda: deque(maxlen=100_000))  # s, read → written

    def summary(self) -> dict:
        delays = sorted(self.delays)
        pick = (lambda q: round(delays[min(len(delays) - 1, int(q * len(delays)))] * 1e3, 2)) if delays else (lambda q: None)
        return {
            "units": self.units, "forwarded": self.forwarded, "lost": self.lost, "partitioned": self.partitioned,
            "bytes": self.bytes, "delay_ms": {"p50": pick(0.5), "p99": pick(0.99), "max": pick(1.0)},
        }


class Network:
    """The shared state of every relay in the process: the fault profile and the partition."""

    def __init__(self, profile: FaultProfile, seed: int) -> None:
        self.profile = profile
        self.rng = random.Random(seed)
        self.connected = asyncio.Event()  # set: traffic flows; clear: partitioned
        self.connected.set()
        self.stats: dict[str, DirectionStats] = {}
        self._stall: asyncio.TimerHandle | None = None

    def direction(self, name: str) -> DirectionStats:
        return self.stats.setdefault(name, DirectionStats())

    def partition(self) -> None:
        self.connected.clear()

    def heal(self) -> None:
        if self._stall is not None:
            self._stall.cancel()
            self._stall = None
        self.connected.set()

    def stall(self, seconds: float) -> None:
        self.partition()
        self._stall = asyncio.get_running_loop().call_later(seconds, self.heal)


class TcpRelay:
    """Accepts on ``listen``; each connection is relayed to ``target`` through the faults."""

    def __init__(self, network: Network, listen: tuple[str, int], target: tuple[str, int]) -> None:
        self.network = network
        self.listen = listen
        self.target = target
        self.name = f"tcp {listen[0]}:{listen[1]}"
        self.server: asyncio.Server | None = None

    async def start(self) -> None:
        self.server = await asyncio.start_server(self._accept, *self.listen)

    async def _accept(self, client_reader: asyncio.StreamReader, client_writer: asyncio.StreamWriter) -> None:
        await self.network.connected.wait()  # a partitioned network completes no new connection
        try:
            target_reader, target_writer = await asyncio.open_connection(*self.target)
        except OSError:
            client_writer.close()
            return
        try:
            await asyncio.gather(
                self._pump(client_reader, target_writer, self.network.direction(f"{self.name} up")),
                self._pump(target_reader, client_writer, self.network.direction(f"{self.name} down")),
                return_exceptions=True,
            )
        except asyncio.CancelledError:  # the relay is quitting
            pass

    async def _pump(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, stats: DirectionStats) -> None:
        """Read chunks, give each a release time, write them in order at that time."""
        queue: asyncio.Queue[tuple[float, float, bytes]] = asyncio.Queue()
        writing = asyncio.create_task(self._write(queue, writer, stats))
        network, last_release = self.network, 0.0
        try:
            while True:
                await network.connected.wait()
                chunk = await reader.read(65536)
                await network.connected.wait()  # a read that completed as the partition began
                now = time.monotonic()
                if not chunk:  # end of stream: the writer closes after the data ahead of it
                    await queue.put((now, last_release, chunk))
                    break
                stats.units += 1
                release = now + network.profile.one_way(network.rng)
                if network.rng.random() < network.profile.loss:
                    stats.lost += 1
                    release += network.profile.retransmit
                last_release = max(last_release, release)
                await queue.put((now, last_release, chunk))
        except (ConnectionError, OSError):
            await queue.put((time.monotonic(), 0.0, b""))
        await writing

    async def _write(self, queue: asyncio.Queue, writer: asyncio.StreamWriter, stats: DirectionStats) -> None:
        try:
            while True:
                arrival, release, chunk = await queue.get()
                delay = release - time.monotonic()
                if delay > 0:
                    await asyncio.sleep(delay)
                await self.network.connected.wait()  # in flight when the partition began
                if not chunk:
                    break
                writer.write(chunk)
                await writer.drain()
                stats.forwarded += 1
                stats.bytes += len(chunk)
                stats.delays.append(time.monotonic() - arrival)
        except (ConnectionError, OSError):
            pass
        finally:
            writer.close()


class _UdpEndpoint(asyncio.DatagramProtocol):
    def __init__(self, on_datagram) -> None:
        self.on_datagram = on_datagram
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, address) -> None:
        self.on_datagram(data, address)


class UdpRelay:
    """Datagrams to ``listen`` go to ``target`` (and replies back) through the faults."""

    def __init__(self, network: Network, listen: tuple[str, int], target: tuple[str, int]) -> None:
        self.network = network
        self.listen = listen
        self.target = target
        self.name = f"udp {listen[0]}:{listen[1]}"
        self.front: _UdpEndpoint | None = None
        self.flows: dict[tuple, _UdpEndpoint | None] = {}  # client address → its upstream socket
        self.pending: dict[tuple, list[bytes]] = {}  # datagrams of flows being opened
        self.last_release: dict[tuple, float] = {}  # per flow and direction: keeps datagrams in order

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        _, self.front = await loop.create_datagram_endpoint(lambda: _UdpEndpoint(self._from_client), local_addr=self.listen)

    def _from_client(self, data: bytes, client) -> None:
        if client not in self.flows:
            self.flows[client] = None  # opening: datagrams wait in ``pending``
            self.pending[client] = [data]
            asyncio.get_running_loop().create_task(self._open_flow(client))
        elif self.flows[client] is None:
            self.pending[client].append(data)
        else:
            self._up(client, data)

    async def _open_flow(self, client) -> None:
        loop = asyncio.get_running_loop()
        _, self.flows[client] = await loop.create_datagram_endpoint(
            lambda: _UdpEndpoint(lambda data, _: self._forward(
                data, lambda d: self.front.transport.sendto(d, client), (client, "down"),
                self.network.direction(f"{self.name} down"))),
            remote_addr=self.target,
        )
        for data in self.pending.pop(client):
            self._up(client, data)

    def _up(self, client, data: bytes) -> None:
        self._forward(data, self.flows[client].transport.sendto, (client, "up"), self.network.direction(f"{self.name} up"))

    def _forward(self, data: bytes, send_to, flow: tuple, stats: DirectionStats) -> None:
        network = self.network
        stats.units += 1
        if not network.connected.is_set():
            stats.partitioned += 1
            return
        if network.rng.random() < network.profile.loss:
            stats.lost += 1
            return
        now = time.monotonic()
        # Strictly later than the previous datagram: timers due at the same time may run in any order.
        release = max(self.last_release.get(flow, 0.0) + 1e-6, now + network.profile.one_way(network.rng))
        self.last_release[flow] = release

        def send() -> None:
            if not network.connected.is_set():  # in flight when the partition began: lost
                stats.partitioned += 1
                return
            send_to(data)
            stats.forwarded += 1
            stats.bytes += len(data)
            stats.delays.append(time.monotonic() - now)

        asyncio.get_running_loop().call_at(release, send)  # the loop clock is time.monotonic()


def _address(text: str) -> tuple[str, int]:
    host, port = text.rsplit(":", 1)
    return host.strip("[]"), int(port)


def _pairs(values: list[str]) -> list[tuple[tuple[str, int], tuple[str, int]]]:
    return [(_address(a), _address(b)) for a, b in (value.split("=", 1) for value in values)]


def _answer(**fields) -> None:
    print(json.dumps({**fields, "t": time.monotonic()}), flush=True)


async def _serve(args: argparse.Namespace) -> None:
    network = Network(FaultProfile(args.delay, args.jitter, args.loss, args.retransmit), args.seed)
    relays = [TcpRelay(network, a, b) for a, b in _pairs(args.tcp)] + [UdpRelay(network, a, b) for a, b in _pairs(args.udp)]
    for relay in relays:
        await relay.start()
    _answer(ready=[relay.name for relay in relays], profile=asdict(network.profile))
    loop = asyncio.get_running_loop()
    while True:
        line = (await loop.run_in_executor(None, sys.stdin.readline)).strip()
        command, *rest = line.split() or ["quit"]
        if command == "partition":
            network.partition()
        elif command == "heal":
            network.heal()
        elif command == "stall":
            network.stall(float(rest[0]))
        elif command == "set":
            for assignment in rest:
                name, value = assignment.split("=", 1)
                setattr(network.profile, name, float(value))
        elif command == "stats":
            _answer(stats={name: stats.summary() for name, stats in network.stats.items()})
            continue
        elif command == "quit":
            _answer(stats={name: stats.summary() for name, stats in network.stats.items()})
            return
        else:
            _answer(error=f"unknown command {line!r}")
            continue
        _answer(ok=command, profile=asdict(network.profile), connected=network.connected.is_set())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tcp", action="append", default=[], metavar="LISTEN=TARGET", help="relay TCP, HOST:PORT=HOST:PORT")
    parser.add_argument("--udp", action="append", default=[], metavar="LISTEN=TARGET", help="relay UDP, HOST:PORT=HOST:PORT")
    parser.add_argument("--delay", type=float, default=0.0, help="s, one way")
    parser.add_argument("--jitter", type=float, default=0.0, help="s, uniform ± around the delay")
    parser.add_argument("--loss", type=float, default=0.0, help="probability per chunk (TCP: retransmitted) or datagram (UDP: dropped)")
    parser.add_argument("--retransmit", type=float, default=0.2, help="s a lost TCP chunk waits (default 0.2)")
    parser.add_argument("--seed", type=int, default=0)
    asyncio.run(_serve(parser.parse_args(argv)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
