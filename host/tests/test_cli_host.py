"""`rtod host` and the host configuration."""
import argparse
import json
import socket
import threading
import time

import numpy as np
import pytest

from rtod_link import protocol
from rtod_tools import cli_host
from rtod_host import config
from rtod_host.config import ConfigError, HostConfig
from rtod_host.peer import BridgePeer
from rtod_link.protocol import MsgType, pack_payload
from rtod_host.snn.base import Recording


class FakeBackend:
    name = "fake"

    def __init__(self, fire_every=3):
        self.fire_every, self._t, self._pending, self.n_in, self.closed = fire_every, 0, {}, 0, False

    @property
    def t_ms(self):
        return self._t

    def inject(self):
        self._pending[self._t + 1] = self._pending.get(self._t + 1, 0) + 1

    def step(self):
        out = []
        for _ in range(self._pending.pop(self._t, 0)):
            self.n_in += 1
            if self.n_in % self.fire_every == 0:
                out = [0]
        self._t += 1
        return out

    def recording(self):
        n = self._t
        return Recording(np.arange(n), np.zeros(n), np.zeros(n), np.zeros(0, np.int64), np.zeros(0, np.int64))

    def close(self):
        self.closed = True


def free_port(ip="127.0.0.1"):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((ip, 0))
    port = s.getsockname()[1]
    s.close()
    return port


class SynthRobot:
    """A test-build robot on loopback: opens the host's session (as the
    bridge: BridgePeer), waits for CMD_SYNTH, then sends the fixed ToF every
    20 ms; collects SPIKE datagrams."""

    def __init__(self, key=None):
        self.bridge = BridgePeer(key=key)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.005)
        self.addr = self.sock.getsockname()
        self.commands, self.spikes = [], []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)

    def run(self):
        host, tof, next_send = None, None, 0.0
        deadline = time.monotonic() + 10
        quiet_until = None
        while time.monotonic() < deadline:
            if self.stop.is_set():  # drain what is still on its way, then stop
                quiet_until = quiet_until or time.monotonic() + 0.2
                if time.monotonic() >= quiet_until:
                    break
            if host and not self.stop.is_set() and tof is not None and time.monotonic() >= next_send:
                self.sock.sendto(self.bridge.encode(MsgType.TOF, pack_payload(MsgType.TOF, tof, 0)), host)
                next_send = time.monotonic() + 0.02
            try:
                data, src = self.sock.recvfrom(64)
            except (socket.timeout, BlockingIOError):
                continue
            m, replies = self.bridge.receive(data)
            for r in replies:
                self.sock.sendto(r, src)
            if m is None:
                continue
            if m.type == MsgType.CMD_SYNTH:
                host = src
                self.commands.append(m.fields())
                if m.fields()[0] == protocol.SynthMode.FIXED:
                    tof = m.fields()[1]
            elif m.type == MsgType.CMD_TELEMETRY:
                self.commands.append(m.fields())
            elif m.type == MsgType.SPIKE:
                self.spikes.append(m.fields())

    def close(self):
        self.stop.set()
        self.thread.join(5)
        self.sock.close()


def reference_available():
    try:
        from rtod_host import snn
        return hasattr(snn, "make_backend") and hasattr(snn, "load_network")
    except ImportError:
        return False


@pytest.mark.parametrize("kind", ["fake", "reference"])
def test_host_runs_against_peer_json(kind, tmp_path, capsys):
    if kind == "reference" and not reference_available():
        pytest.skip("rtod_host.snn.make_backend not available yet")
    factory = (lambda cfg: FakeBackend()) if kind == "fake" else None
    robot = SynthRobot()
    robot.thread.start()
    bind_port = free_port()
    out = tmp_path / "run"
    try:
        rc = cli_host.main(["--duration", "1", "--robot", f"127.0.0.1:{robot.addr[1]}",
                            "--bind", f"127.0.0.1:{bind_port}", "--json", "--synth-tof", "0" if kind == "fake" else "60",
                            "--telemetry", "0x01", "--status-every", "0.3", "--out", str(out)],
                           backend_factory=factory)
    finally:
        robot.close()
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    res = json.loads(cap.out)
    assert res["run"]["ticks"] == 1000 and res["run"]["stopped_by"] == "duration"
    assert res["local_addr"] == f"127.0.0.1:{bind_port}"
    st = res["stack"]
    assert st["tof_received"] >= 1 and st["injected"] > 0 and st["output_spikes"] > 0
    assert st["link"]["dropped"] == 0
    assert robot.commands[0][0] == protocol.SynthMode.FIXED and robot.commands[1] == (1,)
    assert len(robot.spikes) == st["output_spikes"]  # loopback: all of them arrived
    assert "tick=" in cap.err  # status lines go to stderr with --json
    assert "datagrams are NOT authenticated" in cap.err   # no key file: the warning
    s = json.loads((out / "summary.json").read_text())
    assert s["output_spikes"] == st["output_spikes"]
    z = np.load(out / "timelines.npz")
    assert len(z["output_t_ms"]) == st["output_spikes"] and "rec_v" in z.files


def test_host_text_summary(capsys):
    rc = cli_host.main(["--duration", "0.05", "--robot", "127.0.0.1:9", "--bind", "127.0.0.1:0",
                        "--status-every", "0"], backend_factory=lambda cfg: FakeBackend())
    cap = capsys.readouterr()
    assert rc == 1   # nobody at 127.0.0.1:9: never a session
    assert "host: 50 ticks" in cap.out and "tick lateness" in cap.out
    assert "error: no answer from the robot at 127.0.0.1:9" in cap.err


def test_register_with_subparsers():
    p = argparse.ArgumentParser(prog="rtod")
    sub = p.add_subparsers(dest="command")
    cli_host.register(sub)
    args = p.parse_args(["host", "--robot", "1.2.3.4:5", "--synth-ramp", "60,3000,30", "--telemetry", "7"])
    assert args.func is cli_host.run and args.robot == "1.2.3.4:5" and args.telemetry == 7
    assert cli_host.parse_synth(args) == (protocol.SynthMode.TRIANGLE, 60, 3000, 30)
    with pytest.raises(SystemExit):
        p.parse_args(["host", "--synth-tof", "60", "--synth-ramp", "1,2,3"])


@pytest.mark.parametrize("argv, msg", [
    (["--robot", "1.2.3.4"], "--robot: expected IP:PORT"),
    (["--robot", "1.2.3.4:99999"], "--robot: expected a UDP port"),
    (["--bind", "no.such.host.invalid:1"], "not an IPv4 address"),
    (["--duration", "-1"], "--duration: expected a number >= 0"),
    (["--synth-ramp", "1,2"], "--synth-ramp: expected A,B,STEP"),
    (["--synth-tof", "70000"], "--synth-tof"),
    (["--telemetry", "0x100"], "--telemetry"),
])
def test_bad_flags_exit_2(argv, msg, capsys):
    rc = cli_host.main(argv, backend_factory=lambda cfg: FakeBackend())
    err = capsys.readouterr().err
    assert rc == 2 and msg in err and err.startswith("rtod host: error:")


@pytest.mark.parametrize("text, msg", [
    ("[robot]\nprot = 8888\n", "unknown key robot.prot"),
    ("[robt]\nip = '1.2.3.4'\n", "unknown section [robt]"),
    ("[robot]\nport = 'x'\n", "robot.port: expected a UDP port"),
    ("[backend]\nmode = 'float32'\n", "backend.mode: expected one of fixed, float64"),
    ("[run]\nduration_s = -2\n", "run.duration_s"),
    ("robot = 3\n", "[robot] must be a table"),
    ("[robot\n", "not valid TOML"),
])
def test_bad_config_file_exit_2(text, msg, tmp_path, capsys):
    f = tmp_path / "host.toml"
    f.write_text(text)
    rc = cli_host.main(["--config", str(f)], backend_factory=lambda cfg: FakeBackend())
    err = capsys.readouterr().err
    assert rc == 2 and msg in err, err


def test_missing_config_file_exit_2(tmp_path, capsys):
    rc = cli_host.main(["--config", str(tmp_path / "nope.toml")], backend_factory=lambda cfg: FakeBackend())
    assert rc == 2 and "cannot read config file" in capsys.readouterr().err


def test_missing_backend_exit_2(capsys):
    # either rtod_host.snn is not there yet, or it does not know this name
    rc = cli_host.main(["--backend", "no-such-backend", "--duration", "0.01", "--bind", "127.0.0.1:0"])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("rtod host: error:") and ("backend" in err or "SNN" in err)


def test_backend_import_error_exit_2(capsys):
    def factory(cfg):
        raise cli_host.HostError("backend 'nest' is not available: a dependency is missing (No module named 'nest')")
    rc = cli_host.main(["--backend", "nest"], backend_factory=factory)
    assert rc == 2 and "dependency is missing" in capsys.readouterr().err


def test_bind_in_use_exit_2(capsys):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    try:
        be = FakeBackend()
        rc = cli_host.main(["--bind", f"127.0.0.1:{s.getsockname()[1]}"], backend_factory=lambda cfg: be)
    finally:
        s.close()
    assert rc == 2 and "cannot bind UDP" in capsys.readouterr().err and be.closed


# ------------------------------------------------------------------ config

def test_default_toml_equals_builtin_defaults():
    assert config.load_file(config.DEFAULT_TOML) == HostConfig()
    d = HostConfig()
    assert d.robot == ("192.168.4.1", 8888) and d.bind == ("0.0.0.0", 8889)
    assert d.backend == "reference" and d.mode == "fixed"


def test_file_then_flags(tmp_path):
    f = tmp_path / "h.toml"
    f.write_text('[robot]\nip = "127.0.0.2"\nport = 9000\n[backend]\nmode = "float64"\noptions = { x = 1 }\n'
                 '[network]\nfile = "net.toml"\n[run]\nduration_s = 3\n')
    cfg = config.load(f, robot="127.0.0.3:9001", duration_s=5.0)
    assert cfg.robot == ("127.0.0.3", 9001) and cfg.mode == "float64" and cfg.duration_s == 5.0
    assert cfg.backend_options == {"x": 1}
    assert cfg.network_file == str(tmp_path / "net.toml")  # relative to the config file
    assert config.load(f).robot == ("127.0.0.2", 9000)


def test_parse_addr():
    assert config.parse_addr("localhost:8888", "x") == ("127.0.0.1", 8888)
    with pytest.raises(ConfigError):
        config.parse_addr("1.2.3.4:0", "x")
    assert config.parse_addr("0.0.0.0:0", "x", allow_zero_port=True) == ("0.0.0.0", 0)


@pytest.mark.parametrize("signame,why", [("SIGINT", "interrupt"), ("SIGTERM", "terminate")])
def test_a_signal_stops_cleanly_and_writes(tmp_path, signame, why):
    import os
    import signal
    import subprocess
    import sys
    host_dir = str(__import__("pathlib").Path(cli_host.__file__).resolve().parents[1])
    script = (
        "import sys, numpy as np\n"
        "from rtod_tools import cli_host\n"
        "from rtod_host.snn.base import Recording\n"
        "class B:\n"
        "    name = 'fake'\n"
        "    t_ms = 0\n"
        "    def inject(self): pass\n"
        "    def step(self): return []\n"
        "    def recording(self): z = np.zeros(0); return Recording(z, z, z, z, z)\n"
        "    def close(self): pass\n"
        "sys.exit(cli_host.main(sys.argv[1:], backend_factory=lambda cfg: B()))\n")
    env = dict(os.environ, PYTHONPATH=host_dir)
    p = subprocess.Popen([sys.executable, "-c", script, "--bind", "127.0.0.1:0", "--robot", "127.0.0.1:9",
                          "--out", str(tmp_path / "o"), "--status-every", "0"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = p.stdout.readline()  # "rtod host: listening on ..." once the runner is about to start
        assert "listening" in line
        time.sleep(0.3)
        p.send_signal(getattr(signal, signame))
        out, err = p.communicate(timeout=10)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 1, err   # stopped cleanly, but no robot ever answered (127.0.0.1:9)
    assert "no answer from the robot at 127.0.0.1:9" in err
    assert f"stopped by {why}" in out
    assert (tmp_path / "o" / "summary.json").exists() and (tmp_path / "o" / "timelines.npz").exists()


def test_host_with_a_key_file_talks_to_a_keyed_robot_and_does_not_warn(tmp_path, capsys):
    key = b"rtod-rig-test-key-not-secret"
    kf = tmp_path / "link.key"
    kf.write_bytes(key + b"\n")
    robot = SynthRobot(key=key)
    robot.thread.start()
    try:
        rc = cli_host.main(["--duration", "0.6", "--robot", f"127.0.0.1:{robot.addr[1]}",
                            "--bind", f"127.0.0.1:{free_port()}", "--json", "--synth-tof", "0",
                            "--key-file", str(kf), "--status-every", "0"],
                           backend_factory=lambda cfg: FakeBackend())
    finally:
        robot.close()
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    assert "NOT authenticated" not in cap.err
    st = json.loads(cap.out)["stack"]
    assert st["session"]["authenticated"] and st["session"]["open"]
    assert st["tof_received"] >= 1 and st["link"]["auth"] == {"unauthenticated": 0, "bad_tag": 0, "tagged": 0}
    assert robot.bridge.counters["auth"] == 0 and robot.spikes


def test_a_bad_key_file_exits_2(tmp_path, capsys):
    kf = tmp_path / "short.key"
    kf.write_text("too-short")
    assert cli_host.main(["--key-file", str(kf), "--duration", "0.1"], backend_factory=lambda cfg: FakeBackend()) == 2
    assert "16..64" in capsys.readouterr().err
    assert cli_host.main(["--key-file", str(tmp_path / "none"), "--duration", "0.1"],
                         backend_factory=lambda cfg: FakeBackend()) == 2
    assert "cannot read" in capsys.readouterr().err


def test_an_unwritable_out_dir_is_an_error_before_the_run(capsys):
    assert cli_host.main(["--out", "/proc/rtod-no-such-dir/x", "--duration", "10"],
                         backend_factory=lambda cfg: FakeBackend()) == 2
    err = capsys.readouterr().err
    assert "--out /proc/rtod-no-such-dir/x: cannot write there" in err and "listening" not in err


def test_a_host_alone_warns_says_so_and_exits_1_naming_the_robot(capsys):
    """Nobody at the robot's address: a warning once ALONE_WARN_MS have
    passed without a session, the status line says so, exit 1 at the end."""
    rc = cli_host.main(["--duration", "2.6", "--robot", "127.0.0.9:8888", "--bind", "127.0.0.1:0",
                        "--status-every", "2.5"], backend_factory=lambda cfg: FakeBackend())
    cap = capsys.readouterr()
    assert rc == 1
    warn = "rtod host: warning: no answer from the robot at 127.0.0.9:8888"
    assert cap.err.count(warn) == 1
    assert "error: no answer from the robot at 127.0.0.9:8888" in cap.err
    status = [ln for ln in cap.out.splitlines() if ln.startswith("[")]
    assert status and "(no answer from the robot at 127.0.0.9:8888)" in status[-1]

