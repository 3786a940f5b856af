"""Bus supervision: one python-can bus, its failures and its recovery.

States of a :class:`BusLink`::

    OK ──send/recv raises CanError──▶ FAILING ──reopen_after consecutive failures──▶ REOPENING
    OK ──error frame CAN_ERR_BUSOFF──▶ BUS_OFF ──error frame CAN_ERR_RESTARTED──▶ OK
                                       BUS_OFF ──no restart within busoff_timeout──▶ REOPENING
    REOPENING ──bus factory succeeds──▶ OK     (retried with exponential backoff)

Error frames follow ``linux/can/error.h`` (class bits in the arbitration id):
``0x40`` CAN_ERR_BUSOFF, ``0x100`` CAN_ERR_RESTARTED; other classes are
counted. On SocketCAN the kernel restarts a bus-off controller by itself when
``restart-ms`` is set; other interfaces (and a kernel without restart-ms)
need the bus closed and re-opened, hence the timeout.

Every transition back to OK is reported once by :meth:`BusLink.service`, so
the driver can re-enable the actuators on that bus (they may have dropped
their power stage on losing communication).
"""

from __future__ import annotations

import enum
import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import can

from seiko.adapters.can.joint_map import ChannelConfig

log = logging.getLogger(__name__)

CAN_ERR_BUSOFF = 0x40
CAN_ERR_RESTARTED = 0x100


class LinkState(str, enum.Enum):
    OK = "ok"
    FAILING = "failing"
    BUS_OFF = "bus_off"
    REOPENING = "reopening"


@dataclass(frozen=True)
class BusStatus:
    """Health of one bus (counters since the driver started)."""

    channel: str
    interface: str
    state: LinkState
    io_errors: int
    error_frames: int
    bus_offs: int
    reopens: int
    last_error: str | None


class BusLink:
    """One channel's bus with failure accounting and re-open with backoff.

    ``factory`` opens the bus (e.g. :meth:`ChannelConfig.open`). Times are
    monotonic seconds passed in by the caller, so the link has no clock of its own.
    """

    def __init__(
        self,
        config: ChannelConfig,
        factory: Callable[[ChannelConfig], can.BusABC],
        *,
        reopen_after: int = 3,
        busoff_timeout: float = 0.5,
        backoff: tuple[float, float] = (0.05, 2.0),
        send_timeout: float = 0.001,
        max_rx_per_call: int = 1000,
    ) -> None:
        self.config = config
        self._factory = factory
        self._reopen_after = reopen_after
        self._busoff_timeout = busoff_timeout
        self._backoff_min, self._backoff_max = backoff
        self._backoff = self._backoff_min
        self._send_timeout = send_timeout
        self._max_rx = max_rx_per_call
        self.bus: can.BusABC | None = None
        self.state = LinkState.OK
        self._failures = 0
        self._since = 0.0  # when BUS_OFF started / when the next reopen is due
        self._recovered = False
        self.io_errors = self.error_frames = self.bus_offs = self.reopens = 0
        self.last_error: str | None = None

    def open(self) -> None:
        """Open the bus; a ``can.CanInitializationError`` naming the channel when it cannot be
        opened (a bus that cannot open at start-up is a setup error: no interface, no such device)."""
        try:
            self.bus = self._factory(self.config)
        except (can.CanError, OSError, ValueError) as exc:
            config = self.config
            mapped = "" if config.channel == config.name else f" (the map's {config.name})"
            raise can.CanInitializationError(
                f"cannot open {config.interface} channel {config.channel!r}{mapped}: {exc}"
            ) from exc
        self.state = LinkState.OK

    def close(self) -> None:
        if self.bus is not None:
            try:
                self.bus.shutdown()
            except (can.CanError, OSError) as exc:
                log.warning("%s: shutdown failed: %s", self.config.name, exc)
            self.bus = None

    @property
    def usable(self) -> bool:
        """Whether frames can be sent (OK, or FAILING but not yet closed)."""
        return self.bus is not None and self.state in (LinkState.OK, LinkState.FAILING)

    def send(self, frames: Iterable[can.Message]) -> bool:
        """Send ``frames`` in order; on the first failure stop and return False."""
        if not self.usable:
            return False
        assert self.bus is not None
        try:
            for frame in frames:
                self.bus.send(frame, timeout=self._send_timeout)
        except (can.CanError, OSError) as exc:
            self._failure(f"send: {exc}")
            return False
        self._success()
        return True

    def receive(self, now: float) -> list[can.Message]:
        """Every data frame waiting (error frames are consumed here; read in BUS_OFF too,
        since the restart is reported by one)."""
        if self.bus is None or self.state == LinkState.REOPENING:
            return []
        assert self.bus is not None
        frames = []
        try:
            for _ in range(self._max_rx):
                msg = self.bus.recv(timeout=0.0)
                if msg is None:
                    break
                if msg.is_error_frame:
                    self._error_frame(msg.arbitration_id, now)
                else:
                    frames.append(msg)
        except (can.CanError, OSError) as exc:
            self._failure(f"receive: {exc}")
        return frames

    def service(self, now: float) -> bool:
        """Housekeeping (bus-off timeout, due re-opens). True once after each recovery to OK."""
        if self.state == LinkState.FAILING and self._failures >= self._reopen_after:
            self._schedule_reopen(now, f"{self._failures} consecutive failures")
        elif self.state == LinkState.BUS_OFF and now - self._since > self._busoff_timeout:
            self._schedule_reopen(now, f"no restart {self._busoff_timeout:g} s after bus-off")
        if self.state == LinkState.REOPENING and now >= self._since:
            try:
                self.bus = self._factory(self.config)
            except (can.CanError, OSError, ValueError) as exc:
                self.last_error = f"reopen: {exc}"
                self._since = now + self._backoff
                log.warning("%s: reopen failed (%s); next try in %.2f s", self.config.name, exc, self._backoff)
                self._backoff = min(2 * self._backoff, self._backoff_max)
            else:
                log.info("%s: bus re-opened", self.config.name)
                self.reopens += 1
                self._backoff = self._backoff_min
                self._failures = 0
                self.state = LinkState.OK
                self._recovered = True
        recovered, self._recovered = self._recovered, False
        return recovered

    def status(self) -> BusStatus:
        return BusStatus(
            channel=self.config.name,
            interface=self.config.interface,
            state=self.state,
            io_errors=self.io_errors,
            error_frames=self.error_frames,
            bus_offs=self.bus_offs,
            reopens=self.reopens,
            last_error=self.last_error,
        )

    def _failure(self, what: str) -> None:
        self.io_errors += 1
        self._failures += 1
        self.last_error = what
        if self.state == LinkState.OK:
            log.warning("%s: %s", self.config.name, what)
            self.state = LinkState.FAILING

    def _success(self) -> None:
        self._failures = 0
        if self.state == LinkState.FAILING:
            self.state = LinkState.OK
            self._recovered = True

    def _error_frame(self, error_class: int, now: float) -> None:
        self.error_frames += 1
        if error_class & CAN_ERR_BUSOFF:
            self.bus_offs += 1
            self.last_error = "bus-off"
            if self.state != LinkState.BUS_OFF:
                log.warning("%s: bus-off", self.config.name)
                self.state, self._since = LinkState.BUS_OFF, now
        elif error_class & CAN_ERR_RESTARTED and self.state == LinkState.BUS_OFF:
            log.info("%s: controller restarted after bus-off", self.config.name)
            self.state = LinkState.OK
            self._recovered = True
        else:
            self.last_error = f"error frame, class {error_class:#x}"

    def _schedule_reopen(self, now: float, why: str) -> None:
        log.warning("%s: closing bus (%s); re-opening", self.config.name, why)
        self.close()
        self.state, self._since = LinkState.REOPENING, now
