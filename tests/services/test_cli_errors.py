"""Every ordinary mistake gets one line, ``seiko <command>: <reason>``, and exit code 2.

Each case runs the real command line in its own process, as a user would, and checks the
whole of stderr: one line, the command named, the reason in it, and no traceback. Every process
that could reach the network is pointed at a loopback port that nothing listens on, so that a
robot someone runs on the default port is never touched.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from seiko.services.launch.local_stack import free_port

REPOSITORY = Path(__file__).resolve().parents[2]
GO2_MAP = str(REPOSITORY / "deploy" / "can" / "quadruped_go2_mit.toml")


def seiko(*args: str, env: dict[str, str] | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "seiko.services.cli", *args], capture_output=True, text=True, timeout=timeout, env=env,
    )


def assert_one_line(done: subprocess.CompletedProcess, command: str, reason: str) -> str:
    """Exit code 2 and exactly one stderr line, ``seiko COMMAND: ...`` containing ``reason``."""
    assert "Traceback" not in done.stderr + done.stdout, done.stderr
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"seiko {command}: "), lines[0]
    assert reason in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def nowhere() -> str:
    """A loopback endpoint nothing listens on."""
    return f"tcp/127.0.0.1:{free_port()}"


@pytest.fixture
def busy_port() -> Iterator[int]:
    """A port on 127.0.0.1 that this test holds, listening."""
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        yield held.getsockname()[1]


# --- presets, scenarios, joint maps ---------------------------------------------------------------


@pytest.mark.parametrize("command", [
    ["robot"],
    ["adapter", "sim"],
    ["adapter", "can", "--map", GO2_MAP],
    ["monitor", "--save", "{tmp}/never.rrd"],
])
def test_an_unknown_preset_is_named_with_the_presets_there_are(command, tmp_path, nowhere):
    endpoint = ["--listen" if command[0] == "robot" else "--connect", nowhere]
    done = seiko(*[part.format(tmp=tmp_path) for part in command], "--preset", "tallos", *endpoint)
    line = assert_one_line(done, command[0], "unknown preset 'tallos'")
    assert "talos" in line.split("presets:", 1)[1] and "go2" in line


def test_a_missing_preset_file_is_named(tmp_path, nowhere):
    missing = tmp_path / "mine.toml"
    assert_one_line(seiko("robot", "--preset", str(missing), "--listen", nowhere), "robot", str(missing))


@pytest.mark.parametrize("command", [
    ["operator", "--input", "scenario:{missing}"],
    ["adapter", "sim", "--backend", "mujoco", "--scenario", "{missing}"],
    ["monitor", "--save", "{tmp}/never.rrd", "--scenario", "{missing}"],
])
def test_a_missing_scenario_file_is_named(command, tmp_path, nowhere):
    missing = str(tmp_path / "nowhere.toml")
    done = seiko(*[part.format(missing=missing, tmp=tmp_path) for part in command], "--connect", nowhere)
    assert_one_line(done, command[0], f"no such scenario file: {missing}")


def test_a_malformed_scenario_says_where(tmp_path, nowhere):
    scenario = tmp_path / "bad.toml"
    scenario.write_text('robot = "talos"\nduration = "long"\n')
    done = seiko("operator", "--input", f"scenario:{scenario}", "--connect", nowhere)
    assert_one_line(done, "operator", str(scenario))


def test_an_unknown_operator_input_lists_the_inputs(nowhere):
    line = assert_one_line(seiko("operator", "--input", "joystick", "--connect", nowhere), "operator", "unknown input 'joystick'")
    assert all(name in line for name in ("scenario:FILE", "keyboard", "gamepad"))


def test_a_missing_joint_map_is_named(tmp_path, nowhere):
    missing = str(tmp_path / "map.toml")
    done = seiko("adapter", "can", "--preset", "go2", "--map", missing, "--connect", nowhere)
    assert_one_line(done, "adapter", f"no such joint map file: {missing}")


# --- the network ----------------------------------------------------------------------------------


@pytest.mark.parametrize("command", [["robot"], ["router"], ["adapter", "sim"]])
def test_a_port_in_use_is_said_so(command, busy_port):
    done = seiko(*command, "--listen", f"tcp/127.0.0.1:{busy_port}")
    line = assert_one_line(done, command[0], f"port 127.0.0.1:{busy_port} is already in use")
    assert ".rs:" not in line  # not Zenoh's Rust source locations


def test_the_monitors_viewer_port_in_use_is_said_so(busy_port, nowhere):
    done = seiko("monitor", "--serve", "--grpc-port", str(busy_port), "--web-port", "0", "--connect", nowhere)
    assert_one_line(done, "monitor", f"port 127.0.0.1:{busy_port} is already in use")


@pytest.mark.parametrize("command", [["robot"], ["operator"], ["adapter", "sim"], ["monitor"]])
def test_a_robot_id_that_is_not_a_key_chunk_is_an_argument_error(command, nowhere):
    """Caught where it is typed, as argparse reports a bad argument: its usage, then one line."""
    done = seiko(*command, "--robot-id", "lab/talos", "--connect", nowhere)
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith(f"seiko {' '.join(command)}: error: argument --robot-id: robot id 'lab/talos'"), last


def test_an_endpoint_zenoh_cannot_parse_is_quoted():
    assert_one_line(seiko("operator", "--connect", "127.0.0.1:7447"), "operator", "127.0.0.1:7447")


def test_a_missing_zenoh_configuration_file_is_named(tmp_path):
    missing = str(tmp_path / "router.json5")
    assert_one_line(seiko("router", "--zenoh-config", missing), "router", f"no such Zenoh configuration file: {missing}")


def router_config(tmp_path: Path, **tls: str) -> Path:
    """A loopback router configuration with a password file (``users.txt``, absent unless
    written) and, given ``tls`` file settings, a TLS section."""
    tls_section = ", ".join(f'{key}: "{value}"' for key, value in tls.items())
    config = tmp_path / "router.json5"
    config.write_text(
        '{ mode: "router", listen: { endpoints: ["tcp/127.0.0.1:0"] }, scouting: { multicast: { enabled: false } },\n'
        f'  transport: {{ link: {{ tls: {{ {tls_section} }} }},\n'
        f'               auth: {{ usrpwd: {{ dictionary_file: "{tmp_path / "users.txt"}" }} }} }} }}\n'
    )
    return config


def test_a_missing_password_file_is_named_with_its_setting(tmp_path):
    done = seiko("router", "--zenoh-config", str(router_config(tmp_path)))
    assert_one_line(done, "router", f"transport/auth/usrpwd/dictionary_file: no such file: {tmp_path / 'users.txt'}")


def test_a_missing_certificate_is_named_with_its_setting(tmp_path):
    (tmp_path / "users.txt").write_text("operator:secret\n")
    (tmp_path / "ca.pem").write_text("")
    config = router_config(tmp_path, root_ca_certificate=str(tmp_path / "ca.pem"),
                           listen_certificate=str(tmp_path / "router.pem"))
    done = seiko("router", "--zenoh-config", str(config))
    assert_one_line(done, "router", f"transport/link/tls/listen_certificate: no such file: {tmp_path / 'router.pem'}")


# --- hardware ---------------------------------------------------------------------------------------


def test_an_unknown_can_interface_is_named(nowhere):
    done = seiko("adapter", "can", "--preset", "go2", "--map", GO2_MAP, "--interface", "nosuchbus", "--connect", nowhere)
    assert_one_line(done, "adapter", 'Unknown interface type "nosuchbus"')


def test_a_can_channel_that_does_not_open_is_named(nowhere):
    """SocketCAN on a device that does not exist (or on a machine without SocketCAN at all)."""
    done = seiko("adapter", "can", "--preset", "go2", "--map", GO2_MAP, "--interface", "socketcan",
                 "--channel-prefix", "nosuch", "--connect", nowhere)
    assert_one_line(done, "adapter", "cannot open socketcan channel 'nosuchcan0'")


def test_no_game_controller_is_said_so(nowhere):
    """No controller on this machine (SDL with dummy video: a headless CI machine has none)."""
    done = seiko("operator", "--input", "gamepad", "--connect", nowhere)
    assert_one_line(done, "operator", "no game controller found")


def test_no_pygame_is_said_so_with_what_to_install(tmp_path, nowhere):
    shadow = tmp_path / "shadow"
    shadow.mkdir()
    (shadow / "pygame.py").write_text('raise ModuleNotFoundError("No module named \'pygame\'", name="pygame")\n')
    env = {**os.environ, "PYTHONPATH": str(shadow)}
    done = seiko("operator", "--input", "gamepad", "--connect", nowhere, env=env)
    assert_one_line(done, "operator", "needs pygame")


# --- discoverability ----------------------------------------------------------------------------


@pytest.mark.parametrize("command", [["robot"], ["adapter", "sim"], ["adapter", "can"]])
def test_the_help_of_every_process_with_a_preset_lists_the_shipped_presets(command):
    from seiko.preset import available_presets

    done = seiko(*command, "--help")
    assert done.returncode == 0, done.stderr
    text = " ".join(done.stdout.split())  # argparse wraps the help
    assert all(f"{name}," in text or f"{name}, or a preset" in text for name in available_presets()), text
