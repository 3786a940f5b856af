"""``seiko monitor``: the Rerun dashboard of a running robot, fed live over Zenoh.

It asks the robot's ``info`` for its preset, subscribes to every topic of the robot (reference,
status, joints/state, cmd/effectors, cmd/contacts, wrench/*, the liveliness tokens) and draws
them with ``seiko.services.monitor.dashboard``: the 3D scene of the newest reference at ``--scene-rate`` (30 Hz),
the measured ghost at ``--ghost-rate`` (10 Hz), the references' scalars decimated to
``--plot-sample-rate`` (100 Hz, on the robot's clock), everything sent in batches at ``--plot-rate``
(10 Hz: one call per entity and batch, then Rerun's batcher is flushed at once).

Newest wins: receive queues are bounded and drop their oldest samples, and a reference that
waited more than MAX_BACKLOG in the monitor is counted (``references_stale``) but not plotted. So
what the monitor sends is at most MAX_BACKLOG + 1 / plot_rate + one step old, however slow the
machine, and it never slows the robot down. ``scene_lag_ms`` and ``plot_lag_ms`` measure that
age against the robot's stamps at the moment Rerun's batcher is flushed (not when rows were
queued in it).

Sinks, any combination: ``--save FILE.rrd``; ``--serve``, a ``rerun --serve-web`` bound to
127.0.0.1 (web viewer and gRPC; the URLs are printed); ``--viewer URL``, a running viewer or
server (``rerun --serve-grpc --bind 127.0.0.1`` prints its URL). SIGINT / SIGTERM stop it
cleanly: the last samples are drawn and the recording is flushed and closed.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from urllib.parse import quote

import numpy as np
import rerun as rr
import rerun_cli
import zenoh

from seiko.preset import load_preset
from seiko.protocol import (
    ContactCommand,
    EffectorCommand,
    EffectorCommands,
    JointState,
    Keys,
    PoseMode,
    ProtocolError,
    Reference,
    Status,
    Wrench,
    WrenchFrame,
    decode_info,
)
from seiko.rate_loop import percentiles
from seiko.scenario import load_scenario
from seiko.services import session as zsession
from seiko.services import summary as summaries
from seiko.services import usage
from seiko.services.launch.local_stack import free_port
from seiko.services.monitor.dashboard import APP_ID, Dashboard, blueprint
from seiko.services.parent_death import die_with_parent
from seiko.stop_signals import stop_on_signals

log = logging.getLogger("seiko.monitor")

WRENCH_MAX_AGE = 0.5  # s: a measured wrench older than this is no longer drawn
MAX_BACKLOG = 0.25  # s: a reference that waited longer in the monitor is not plotted (newest wins)


@dataclass
class MonitorConfig:
    robot_id: str = "robot"
    name: str = field(default_factory=lambda: f"monitor-{os.getpid()}")
    preset: str | None = None  # overrides the preset named by the robot's info
    scenario: str | None = None  # a scenario whose props are drawn too
    scene_rate: float = 30.0  # Hz: the 3D scene, events and state lanes
    plot_rate: float = 10.0  # Hz: batches of time series (one send per entity and batch), Rerun flushes
    plot_sample_rate: float = 100.0  # Hz of plotted references, robot clock (0: every reference)
    ghost_rate: float = 10.0  # Hz: the measured posture
    info_timeout: float = 30.0  # s to wait for the robot's info (0: forever)


class ReferenceInbox:
    """Every reference with its arrival time (s, UNIX; for the end-to-end latency), filled by
    Zenoh's callback thread. Bounded: when full, the oldest is dropped, and counted."""

    def __init__(self, capacity: int) -> None:
        self._samples: deque[tuple[float, bytes]] = deque(maxlen=capacity)
        self.dropped = 0

    def __call__(self, sample: zenoh.Sample) -> None:
        if len(self._samples) == self._samples.maxlen:
            self.dropped += 1
        self._samples.append((time.time(), sample.payload.to_bytes()))

    def drain(self) -> list[tuple[float, bytes]]:
        samples = []
        while True:
            try:
                samples.append(self._samples.popleft())
            except IndexError:
                return samples


def drain(subscriber) -> list[zenoh.Sample]:
    """What a ring-channel subscriber holds (its newest samples: older ones were dropped)."""
    samples = []
    while (sample := subscriber.try_recv()) is not None:
        samples.append(sample)
    return samples


class Monitor:
    """Subscriptions of one robot, drawn into a recording by a ``Dashboard``.

    References are all decoded (for the sequence gaps and the end-to-end latency); the scene
    shows the newest, the plots those fresh ones that ``plot_sample_rate`` keeps. Of the other
    topics the newest samples are kept in Zenoh ring channels, which drop the oldest without
    waking Python (joint states and measured wrenches arrive at the adapter's 500 Hz).
    """

    def __init__(self, config: MonitorConfig, session: zenoh.Session, recording: rr.RecordingStream) -> None:
        self.config = config
        self.session = session
        self.recording = recording
        self.keys = k = Keys(config.robot_id)
        self.dashboard: Dashboard | None = None
        ring = zenoh.handlers.RingChannel
        self.references = ReferenceInbox(1024)  # 2 s at 500 Hz
        self._reference_sub = session.declare_subscriber(k.reference, self.references)
        self._subs = {
            "joints/state": session.declare_subscriber(k.joints_state, ring(1)),  # only the newest is drawn
            "wrench": session.declare_subscriber(k.wrench_all, ring(32)),  # a few per effector
            "status": session.declare_subscriber(k.status, ring(64)),
            "cmd/effectors": session.declare_subscriber(k.cmd_effectors, ring(64)),
            "cmd/contacts": session.declare_subscriber(k.cmd_contacts, ring(256)),
            "alive": session.liveliness().declare_subscriber(f"{k.prefix}/alive/**", ring(256), history=True),
        }
        self._token = session.liveliness().declare_token(k.alive("monitor", config.name))
        self.reference: Reference | None = None
        self.joints: JointState | None = None
        self.wrenches: dict[str, tuple[float, Wrench]] = {}  # effector -> (arrival, wrench)
        self.raw: dict[str, tuple[float, EffectorCommand]] = {}  # effector -> (stamp, newest command)
        self.last_command_seq = 0
        self.counts = {
            "references": 0, "references_plotted": 0, "references_stale": 0,
            "statuses": 0, "joint_states": 0, "scene_frames": 0, "malformed": 0,
        }
        # References the network never delivered (gaps in the robot's sequence numbers): the
        # reference key drops under congestion by design; ``references_dropped`` is ours.
        self.references_missed = 0
        # s, at each flush of Rerun's batcher: the newest scene's reference stamp -> now, and
        # each plotted reference's stamp -> now (its scalars leave in that flush)
        self.scene_lags: deque[float] = deque(maxlen=200_000)
        self.plot_lags: deque[float] = deque(maxlen=200_000)
        self.latencies: deque[float] = deque(maxlen=200_000)  # s, operator send -> reference arrival
        self._unplotted: list[float] = []  # stamps of references whose scalars wait for the next plot batch
        self._next_ghost = self._next_plot = 0.0
        self._next_sample = float("-inf")  # robot stamp from which the next reference is plotted

    # --- start-up ------------------------------------------------------------------------------

    def wait_for_info(self, stop: threading.Event) -> dict | None:
        deadline = time.monotonic() + self.config.info_timeout if self.config.info_timeout > 0 else float("inf")
        while not stop.is_set() and time.monotonic() < deadline:
            for reply in self.session.get(self.keys.info, timeout=1.0):
                if reply.ok is not None:
                    try:
                        return decode_info(reply.ok.payload.to_bytes())
                    except ProtocolError as error:
                        log.warning("robot info: %s", error)
            stop.wait(0.2)
        return None

    def start(self, info: dict) -> None:
        preset = load_preset(self.config.preset or info["preset"])
        robot = preset.robot(with_visuals=True)
        if robot.joint_names != info["joint_names"]:
            raise ValueError(f"preset {preset.name!r} does not match the robot's joints; pass --preset")
        props = preset.props + (load_scenario(self.config.scenario).props if self.config.scenario else ())
        self.dashboard = Dashboard(self.recording, preset, robot, props, clock="timestamp", ghost=True)
        self.dashboard.text(time.time(), f"monitoring {self.keys.prefix}: {preset.name}, {info.get('rate_hz', '?')} Hz")
        # What queued while the model loaded is stale: start from fresh samples.
        self.references.drain()
        self.references.dropped = 0  # not the monitor's backlog, and no sequence gap counts them
        for topic, subscriber in self._subs.items():
            if topic != "alive":
                drain(subscriber)
        log.info("monitoring %s (%s)", self.keys.prefix, preset.name)

    # --- the loop ----------------------------------------------------------------------------------

    def run(self, stop: threading.Event) -> dict:
        started = time.time(), time.process_time()
        info = self.wait_for_info(stop)
        if info is None:
            if not stop.is_set():
                log.error("no robot answered on %s", self.keys.info)
            return self.summary(started)
        try:
            self.start(info)
        except (KeyError, ValueError, OSError) as error:  # an unknown or mismatched preset
            log.error("cannot draw %s: %s", self.keys.prefix, error)
            return self.summary(started)
        period = 1.0 / self.config.scene_rate
        deadline = time.monotonic()
        while not stop.is_set():
            self.step()
            deadline += period
            pause = deadline - time.monotonic()
            if pause > 0:
                stop.wait(pause)
            else:
                deadline = time.monotonic()  # behind: skip the missed ticks, don't burst
        self.step(final=True)
        return self.summary(started)

    def step(self, final: bool = False) -> None:
        """Draw everything that arrived since the last step and hand the scene to Rerun (and,
        at ``plot_rate``, the batched time series)."""
        dashboard = self.dashboard
        assert dashboard is not None
        for sample in drain(self._subs["alive"]):
            who = str(sample.key_expr).split("/alive/", 1)[-1]
            dashboard.text(time.time(), f"{who} {'up' if sample.kind == zenoh.SampleKind.PUT else 'gone'}")
        for command in self._decoded("cmd/contacts", ContactCommand):
            what = f"{command.action.name.lower()} {command.effector}"
            dashboard.text(command.header.stamp, f"cmd/contacts from {command.header.sender}: {what}")
        for message in self._decoded("cmd/effectors", EffectorCommands):
            for command in message.commands:
                if command.mode is not PoseMode.NONE:
                    self.raw[command.name] = (message.header.stamp, command)
        for status in self._decoded("status", Status):
            self._status(status)
        received = time.time()
        for arrival, payload in self.references.drain():
            if (reference := self._decode(Reference, payload)) is not None:
                self._reference(arrival, reference, fresh=received - arrival <= MAX_BACKLOG)
        for joints in self._decoded("joints/state", JointState):
            self.joints = joints
            self.counts["joint_states"] += 1
        for sample in drain(self._subs["wrench"]):
            if (wrench := self._decode(Wrench, sample.payload.to_bytes())) is not None:
                self.wrenches[str(sample.key_expr).rsplit("/", 1)[-1]] = (time.time(), wrench)
        self._scene()
        plot = final or time.monotonic() >= self._next_plot
        if plot and self.reference is not None:
            now = time.time()
            dashboard.scalar("/plots/latency/monitor_lag_ms", now, (now - self.reference.header.stamp) * 1e3)
        dashboard.flush(series=plot)
        if plot:
            # Rows wait in Rerun's batcher until it flushes (every 200 ms by default): start that
            # flush now, so that the lag measured here is when the data leaves for the sinks.
            self.recording.flush(timeout_sec=0.0)
            sent = time.time()
            if self.reference is not None:
                self.scene_lags.append(sent - self.reference.header.stamp)
            self.plot_lags.extend(sent - stamp for stamp in self._unplotted)
            self._unplotted = []
            self._next_plot = time.monotonic() + 1.0 / self.config.plot_rate

    def _decoded(self, topic: str, message_type) -> list:
        messages = (self._decode(message_type, sample.payload.to_bytes()) for sample in drain(self._subs[topic]))
        return [message for message in messages if message is not None]

    def _decode(self, message_type, payload: bytes):
        try:
            return message_type.decode(payload)
        except ProtocolError as error:
            self.counts["malformed"] += 1
            log.debug("malformed %s: %s", message_type.__name__, error)
            return None

    def _reference(self, arrival: float, reference: Reference, fresh: bool) -> None:
        """Take in one reference: count it, and plot it if it is ``fresh`` (it did not wait more
        than MAX_BACKLOG here) and due (``plot_sample_rate``)."""
        dashboard = self.dashboard
        t = reference.header.stamp
        previous = self.reference
        self.reference = reference
        self.counts["references"] += 1
        if previous is None:
            # A dashboard that shows the robot but never moves is otherwise silent about why.
            log.info("references arriving (seq %d)", reference.header.seq)
        else:
            self.references_missed += max(0, reference.header.seq - previous.header.seq - 1)
        if reference.command_seq and reference.command_seq != self.last_command_seq:
            # The first reference carrying a new command: operator send -> reference received.
            latency = arrival - reference.command_stamp
            self.latencies.append(latency)
            dashboard.scalar("/plots/latency/end_to_end_ms", t, latency * 1e3)
            self.last_command_seq = reference.command_seq
        # Contact phases are changes, rare and each one meaningful: never decimated.
        dashboard.phases(t, {e.name: e.phase.value for e in reference.effectors})
        if not fresh:
            self.counts["references_stale"] += 1
            return
        if t < self._next_sample:
            return
        if self.config.plot_sample_rate > 0:
            self._next_sample = t + 1.0 / self.config.plot_sample_rate
        if previous is not None:
            dashboard.scalar("/plots/latency/period_ms", t, (t - previous.header.stamp) * 1e3)
        dashboard.posture_scalars(t, reference.tau)
        dashboard.contact_scalars(t, reference.effectors)
        self._unplotted.append(t)
        self.counts["references_plotted"] += 1

    def _status(self, status: Status) -> None:
        dashboard = self.dashboard
        t = status.header.stamp
        dashboard.scalar("/plots/timing/solve_us", t, status.solve_time_us)
        dashboard.scalar("/plots/timing/step_us", t, status.step_time_us)
        dashboard.scalar("/plots/timing/jitter_p99_us", t, status.period_p99_us)
        dashboard.scalar("/plots/equilibrium/base_residual", t, status.base_residual)
        for name, value in status.ratios:
            dashboard.scalar(f"/plots/ratios/top/{name}", t, value)
        dashboard.state("robot", t, status.state, describe="robot")
        dashboard.state("lease", t, status.lease_holder or "nobody", describe="lease holder")
        for effector in status.effectors:  # the lease is per effector: who drives each one
            dashboard.state(f"leases/{effector.name}", t, effector.holder or "nobody")
        for event in status.events:
            dashboard.text(t, event)
        for fault in status.faults:
            dashboard.text(t, f"fault: {fault}", "ERROR")
        for reason, count in status.rejections:
            dashboard.text(t, f"rejected ({count}x): {reason}", "WARN")
        self.counts["statuses"] += 1

    def _scene(self) -> None:
        dashboard, reference = self.dashboard, self.reference
        if reference is None:
            return
        t = reference.header.stamp
        dashboard.scene(t, reference.q, reference.effectors)
        self.counts["scene_frames"] += 1
        for name, (stamp, command) in self.raw.items():
            dashboard.raw_target(stamp, name, command.position, command.orientation)
        self.raw.clear()
        now = time.time()
        fresh = {
            name: (w.frame is WrenchFrame.LOCAL, w.wrench)
            for name, (arrival, w) in self.wrenches.items() if now - arrival < WRENCH_MAX_AGE
        }
        if fresh or self.wrenches:
            dashboard.measured_wrenches(t, reference.q, fresh)
            self.wrenches = {name: v for name, v in self.wrenches.items() if name in fresh}
        if self.joints is not None and time.monotonic() >= self._next_ghost:
            q = self.measured_configuration(self.joints, reference.q)
            if q is not None:
                dashboard.measured(self.joints.header.stamp, q)
            self._next_ghost = time.monotonic() + 1.0 / self.config.ghost_rate

    def measured_configuration(self, joints: JointState, reference_q: np.ndarray) -> np.ndarray | None:
        """The measured q: the measured base pose when the adapter knows it, else the
        reference's base; ``None`` if the joint count does not match the robot."""
        robot = self.dashboard.robot
        if joints.positions.shape != (robot.nj,):
            return None
        base = joints.base_pose if joints.base_pose.shape == (robot.nq_base,) else reference_q[: robot.nq_base]
        return np.concatenate([base, joints.positions])

    def summary(self, started: tuple[float, float]) -> dict:
        wall = time.time() - started[0]

        def stats(values: deque[float]) -> list[float]:
            p50, p99 = percentiles(values)
            return [p50 * 1e3, p99 * 1e3, max(values, default=0.0) * 1e3]

        return {
            **self.counts,
            "references_dropped": self.references.dropped,
            # Each reference the inbox dropped is also a gap in the sequence: not the network's.
            "references_missed": max(0, self.references_missed - self.references.dropped),
            "scene_lag_ms": stats(self.scene_lags),  # p50, p99, max
            "plot_lag_ms": stats(self.plot_lags),
            "end_to_end_latency_ms": stats(self.latencies),
            "cpu_percent": 100.0 * (time.process_time() - started[1]) / wall if wall > 0 else 0.0,
            "duration_s": wall,
        }

    def close(self) -> None:
        for entity in (self._reference_sub, *self._subs.values(), self._token):
            try:
                entity.undeclare()
            except Exception:  # noqa: BLE001 - best effort at shutdown
                pass


# --- viewers ---------------------------------------------------------------------------------------------


def viewer_urls(grpc_port: int, web_port: int) -> tuple[str, str]:
    """``(web, grpc)``: the browser URL of a ``rerun --serve-web`` and its gRPC proxy URL."""
    grpc = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
    return f"http://127.0.0.1:{web_port}/?url={quote(grpc, safe='')}", grpc


class ViewerServer:
    """``rerun --serve-web`` bound to 127.0.0.1: a web viewer over HTTP and the gRPC proxy the
    monitor logs to. (The SDK's ``serve_grpc`` / ``serve_web_viewer`` bind every interface.)"""

    def __init__(self, grpc_port: int, web_port: int, timeout: float = 15.0) -> None:
        self.grpc_port = grpc_port or free_port()
        self.web_port = web_port or free_port()
        self.web_url, self.grpc_url = viewer_urls(self.grpc_port, self.web_port)
        # Its own process group: stopping it reaches the viewer binary even through a wrapper
        # script, and a Ctrl-C meant for the monitor does not kill it before the last flush.
        # Bound to the monitor's life: a monitor killed outright leaves no viewer behind.
        self.process = subprocess.Popen(
            [rerun_executable(), "--serve-web", "--bind", "127.0.0.1",
             "--port", str(self.grpc_port), "--web-viewer-port", str(self.web_port)],
            stdout=subprocess.DEVNULL, env={**os.environ, "RUST_LOG": "warn"}, start_new_session=True,
            preexec_fn=die_with_parent(),
        )
        deadline = time.monotonic() + timeout
        while not _listening(self.grpc_port):
            if self.process.poll() is not None or time.monotonic() > deadline:
                self.stop()
                raise RuntimeError(f"rerun --serve-web did not start on ports {self.grpc_port}/{self.web_port}")
            time.sleep(0.1)

    def stop(self) -> None:
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGTERM)
            try:
                self.process.wait(5.0)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()


def optimize_recording(path: str, timeout: float = 60.0) -> None:
    """Compact a live recording in place with ``rerun rrd optimize``: logging live leaves one small
    chunk per entity and batcher tick (~1 kB of overhead each), compaction makes it ~2.5x smaller
    and quicker to open. On failure the recording is left as it was."""
    temporary = f"{path}.optimizing"
    try:
        done = subprocess.run([rerun_executable(), "rrd", "optimize", path, "-o", temporary],
                              capture_output=True, text=True, timeout=timeout, env={**os.environ, "RUST_LOG": "warn"})
        if done.returncode == 0:
            os.replace(temporary, path)
            return
        log.warning("rerun rrd optimize failed, %s kept as recorded: %s", path, done.stderr.strip()[-500:])
    except (OSError, subprocess.TimeoutExpired) as error:
        log.warning("rerun rrd optimize: %s; %s kept as recorded", error, path)
    if os.path.exists(temporary):
        os.remove(temporary)


def rerun_executable() -> str:
    """The viewer binary shipped in the rerun-sdk wheel (the ``rerun`` on PATH is a Python
    wrapper that runs it as a child), or ``RERUN_CLI_PATH`` as that wrapper honours it."""
    binary = os.environ.get("RERUN_CLI_PATH") or os.path.join(os.path.dirname(rerun_cli.__file__), "rerun")
    return binary if os.path.exists(binary) else "rerun"


def _bindable(port: int) -> bool:
    """Whether a server could listen on 127.0.0.1:``port`` (SO_REUSEADDR, as servers bind: a
    port whose connections are closing still counts as free)."""
    with socket.socket() as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _listening(port: int) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.2):
            return True
    except OSError:
        return False


# --- command line ------------------------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sinks = parser.add_argument_group("rerun sinks (at least one)")
    sinks.add_argument("--save", metavar="FILE.rrd", help="write the recording to this file")
    sinks.add_argument("--serve", action="store_true", help="serve a web viewer on 127.0.0.1 and print its URL")
    sinks.add_argument("--grpc-port", type=int, default=9876, help="--serve: gRPC port (default 9876; 0: a free one)")
    sinks.add_argument("--web-port", type=int, default=9090, help="--serve: web viewer port (default 9090; 0: a free one)")
    sinks.add_argument("--viewer", metavar="URL",
                       help="log to a running viewer or server, e.g. rerun+http://127.0.0.1:9876/proxy")
    parser.add_argument("--preset", help="preset name or TOML path (default: the one the robot's info names)")
    parser.add_argument("--scenario", metavar="FILE", help="also draw this scenario's props")
    parser.add_argument("--scene-rate", type=float, default=30.0, help="Hz of the 3D scene (default 30)")
    parser.add_argument("--plot-rate", type=float, default=10.0, help="Hz of the batched time-series sends (default 10)")
    parser.add_argument("--plot-sample-rate", type=float, default=100.0,
                        help="Hz of the plotted references, on the robot's clock (default 100; 0: every one)")
    parser.add_argument("--ghost-rate", type=float, default=10.0, help="Hz of the measured-posture ghost (default 10)")
    parser.add_argument("--name", help="monitor identity for alive/monitor/<name> (default monitor-<pid>)")
    parser.add_argument("--info-timeout", type=float, default=30.0, help="s to wait for the robot (default 30; 0: forever)")
    parser.add_argument("--summary", metavar="FILE", help="write a JSON summary (counts, drops, lag, CPU) here on exit")
    zsession.add_arguments(parser)


def main(args: argparse.Namespace) -> int:
    if not (args.save or args.serve or args.viewer):
        raise usage.UsageError("choose a sink: --save FILE.rrd, --serve or --viewer URL")
    # The user's files before anything starts (the robot's own preset is only known once it answers).
    if args.preset:
        usage.load_preset(args.preset)
    if args.scenario:
        usage.load_scenario(args.scenario)
    config = MonitorConfig(
        robot_id=args.robot_id, preset=args.preset, scenario=args.scenario, scene_rate=args.scene_rate,
        plot_rate=args.plot_rate, plot_sample_rate=args.plot_sample_rate, ghost_rate=args.ghost_rate, info_timeout=args.info_timeout,
        **({"name": args.name} if args.name else {}),
    )
    stop = threading.Event()
    stop_on_signals(stop)
    server = None
    sinks: list = []
    if args.save:
        sinks.append(rr.FileSink(args.save))
    if args.serve:
        for port, option in ((args.grpc_port, "--grpc-port"), (args.web_port, "--web-port")):
            if port and not _bindable(port):
                raise usage.UsageError(usage.port_in_use(
                    f"127.0.0.1:{port}", f"a Rerun viewer already running? {option} chooses another, 0 any free one"))
        try:
            server = ViewerServer(args.grpc_port, args.web_port)
        except (RuntimeError, OSError) as error:
            print(f"seiko monitor: {error}", file=sys.stderr)
            return 1
        sinks.append(rr.GrpcSink(server.grpc_url))
        print(f"web viewer:    {server.web_url}\nnative viewer: rerun {server.grpc_url}", flush=True)
    if args.viewer:
        sinks.append(rr.GrpcSink(args.viewer))
    recording = rr.RecordingStream(APP_ID)
    recording.set_sinks(*sinks, default_blueprint=blueprint(live=True))
    session = zsession.open_session(args)
    monitor = Monitor(config, session, recording)
    code = 0
    try:
        summary = monitor.run(stop)
        code = 0 if monitor.dashboard is not None else 1
    finally:
        monitor.close()
        zsession.close_session(session)
        recording.flush(timeout_sec=10.0)
        recording.disconnect()
        if server is not None:
            server.stop()
        if args.save:
            optimize_recording(args.save)
    log.info("stopped: %s", summaries.dumps(summary))
    if args.summary:
        summaries.write(args.summary, summary)
    return code
