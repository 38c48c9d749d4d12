"""Tango's start-up runs before any drive is opened (issue 24, item 1): with the Tango
database down, the Tango port taken, or the instance already running (cppTango's "This
server is already running, exiting!"), hexapodd exits having sent nothing to its Galil
controller: galil-sim (--log-commands) logs every command line it receives, and logs none.
Without the order (Tango after the devices) the drive's first connection stops whatever
the controller runs (HX, ST) before the process exits."""
import os
import pathlib
import re
import socket
import subprocess
import tempfile
import time

import pytest
import tango

from conftest import CONFIG, HEXAPODD, Daemon, free_port

SOURCE = pathlib.Path(os.environ.get("HEXAPOD_SOURCE_DIR", pathlib.Path(__file__).parents[3]))
GALIL_SIM = os.environ.get("GALIL_SIM", str(pathlib.Path(HEXAPODD).parents[1] / "sim" / "galil-sim"))


class GalilSim:
    """galil-sim on a free port, every command line it receives in its stderr log."""

    def __init__(self, tmp):
        self.log = os.path.join(tmp, "galil-sim.log")
        self.err = open(self.log, "wb")
        self.proc = subprocess.Popen([str(GALIL_SIM), "--port", "0", "--start-homed", "--log-commands",
                                      "--config", str(SOURCE / "config" / "m3.json")],
                                     stdout=subprocess.PIPE, stderr=self.err, text=True)
        line = self.proc.stdout.readline()
        m = re.match(r"listening [\d.]+:(\d+)", line)
        assert m, line
        self.port = int(m.group(1))

    def commands(self):
        with open(self.log, errors="replace") as f:
            return [line for line in f if line.startswith("galil-sim: command ")]

    def stop(self):
        self.proc.terminate()
        self.proc.wait(timeout=10)
        self.err.close()


@pytest.fixture
def sim():
    with tempfile.TemporaryDirectory(prefix="hxd-sim-") as tmp:
        s = GalilSim(tmp)
        yield s
        s.stop()


def run_refused(tmp, sim, extra, env):
    """hexapodd on the galil-sim with `extra`; returns (exit status, stderr) once it exited."""
    args = [HEXAPODD, "--config", CONFIG, "--port", "0", "--state-dir", os.path.join(tmp, "state"),
            "--drive", f"galil:127.0.0.1:{sim.port}"] + extra
    omni = os.path.join(tmp, "omni")
    os.makedirs(omni, exist_ok=True)
    try:
        out = subprocess.run(args, capture_output=True, text=True, timeout=20,
                             env=dict(os.environ, ORBunixTransportDirectory=omni, **env))
    except subprocess.TimeoutExpired as e:
        raise AssertionError(f"hexapodd did not exit: {e.stderr}")
    return out.returncode, out.stderr


def test_the_database_down_exits_before_the_controller_is_touched(sim):
    with tempfile.TemporaryDirectory(prefix="hxd-") as tmp:
        status, err = run_refused(tmp, sim, ["--tango", "m3"], {"TANGO_HOST": f"127.0.0.1:{free_port()}"})
        assert status != 0
        assert "TANGO database" in err, err
        assert sim.commands() == [], "the drive was opened before Tango's start-up"


def test_the_tango_port_taken_exits_before_the_controller_is_touched(sim):
    with tempfile.TemporaryDirectory(prefix="hxd-") as tmp, socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        status, err = run_refused(tmp, sim, ["--tango-port", str(taken.getsockname()[1])], {})
        assert status == 2, err
        assert "Tango refused to start" in err, err
        assert sim.commands() == [], "the drive was opened before Tango's start-up"


def test_the_instance_already_running_exits_before_the_controller_is_touched(sim):
    # A short directory: omniORB's unix socket path under it must stay short (with a longer
    # one, e.g. /tmp/hexapodd-tango-startup-db-XXXXXXXX/first/omni, the daemon aborts with
    # "buffer overflow detected" as it starts serving, on main's build too).
    with tempfile.TemporaryDirectory(prefix="hxd-") as tmp:
        script = SOURCE / "scripts" / "tango-db.sh"
        out = subprocess.run([str(script), "start", tmp], capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        host = out.stdout.strip().split("=", 1)[1]
        env = dict(os.environ, TANGO_HOST=host, ORBunixTransportDirectory=tmp)
        try:
            subprocess.run(["tango_admin", "--add-server", "hexapodd/m3", "Hexapod", "sim/hexapod/m3"],
                           check=True, env=env, timeout=30)
            home = os.path.join(tmp, "first")
            os.makedirs(home)
            first = Daemon(home, extra=["--tango", "m3"], env={"TANGO_HOST": host})  # on the simulator
            try:
                # cppTango finds an instance running by pinging its admin device: once it answers.
                deadline = time.monotonic() + 20
                while True:
                    try:
                        tango.DeviceProxy(f"tango://{host}/dserver/hexapodd/m3").ping()
                        break
                    except tango.DevFailed:
                        assert time.monotonic() < deadline, "the first daemon's admin device does not answer"
                        time.sleep(0.1)
                status, err = run_refused(os.path.join(tmp, "second"), sim, ["--tango", "m3"], {"TANGO_HOST": host})
                assert status != 0
                assert "already running" in err, err
                assert sim.commands() == [], "the drive was opened before Tango's start-up"
            finally:
                assert first.stop() == 0, first.stderr_text()
        finally:
            subprocess.run([str(script), "stop", tmp], timeout=60)
