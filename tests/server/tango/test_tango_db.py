"""hexapodd with a Tango database: a private MariaDB and DataBaseds (scripts/tango-db.sh),
two daemons registered as hexapodd/m1 (sim/hexapod/m1) and hexapodd/m3 (sim/hexapod/m3),
found by name through TANGO_HOST; one restarted, its clients' events resume; a Tango
client's lock() holds the JSON port's lock."""
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import threading
import time

import pytest
import tango

from conftest import CONFIG, Daemon, JsonClient, wait_state

ON, MOVING, FAULT = tango.DevState.ON, tango.DevState.MOVING, tango.DevState.FAULT
SOURCE = pathlib.Path(os.environ.get("HEXAPOD_SOURCE_DIR", pathlib.Path(__file__).parents[3]))


@pytest.fixture(scope="module")
def database():
    with tempfile.TemporaryDirectory(prefix="hexapodd-tango-db-") as tmp:
        script = SOURCE / "scripts" / "tango-db.sh"
        out = subprocess.run([str(script), "start", tmp], capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        host = out.stdout.strip().split("=", 1)[1]
        env = dict(os.environ, TANGO_HOST=host, ORBunixTransportDirectory=tmp)
        try:
            for member in ("m1", "m3"):
                subprocess.run(["tango_admin", "--add-server", f"hexapodd/{member}", "Hexapod", f"sim/hexapod/{member}"],
                               check=True, env=env, timeout=30)
            os.environ["TANGO_HOST"] = host  # this process's PyTango clients
            yield tmp, host
        finally:
            subprocess.run([str(script), "stop", tmp], timeout=60)


def make_daemon(tmp, member, host):
    """hexapodd --tango MEMBER serving sim/hexapod/MEMBER, its own state and omniORB directories."""
    home = pathlib.Path(tmp) / member
    home.mkdir(exist_ok=True)
    with open(CONFIG) as f:
        config = json.load(f)
    device = config["devices"][0]
    device["name"] = f"sim/hexapod/{member}"
    device["hexapod"] = str(pathlib.Path(CONFIG).parent / device["hexapod"])
    (home / "hexapodd.json").write_text(json.dumps(config))
    return Daemon(str(home), extra=["--tango", member, "--time-scale", "10"], config=str(home / "hexapodd.json"),
                  env={"TANGO_HOST": host})


@pytest.fixture(scope="module")
def daemons(database):
    tmp, host = database
    started = {m: make_daemon(tmp, m, host) for m in ("m1", "m3")}
    yield started
    for d in started.values():
        assert d.stop() == 0, d.stderr_text()


def test_two_daemons_found_by_name(daemons):
    m1, m3 = tango.DeviceProxy("sim/hexapod/m1"), tango.DeviceProxy("sim/hexapod/m3")
    assert m1.state() == ON and m3.state() == ON
    assert tango.Database().get_device_info("sim/hexapod/m3").class_name == "Hexapod"
    assert daemons["m3"].urls == {"sim/hexapod/m3": "sim/hexapod/m3"}
    start3 = m3.read_attribute("z").value
    m1.write_attribute("z", m1.read_attribute("z").value + 0.2)
    assert m1.state() == MOVING and m3.state() == ON  # two platforms, two daemons
    assert wait_state(m1, [ON, FAULT]) == ON, m1.status()
    assert m3.read_attribute("z").value == pytest.approx(start3, abs=0.002)
    assert m1.get_attribute_config("z").unit == "mm"


def test_events_resume_after_a_restart(database, daemons):
    tmp, host = database
    proxy = tango.DeviceProxy("sim/hexapod/m3")
    values = []
    lock = threading.Lock()

    def on_z(event):
        if not event.err:
            with lock:
                values.append((time.monotonic(), event.attr_value.value))

    sub = proxy.subscribe_event("z", tango.EventType.CHANGE_EVENT, on_z)
    try:
        with lock:
            assert values  # the subscription's first event
        assert daemons["m3"].stop() == 0, daemons["m3"].stderr_text()
        daemons["m3"] = make_daemon(tmp, "m3", host)
        restarted = time.monotonic()
        # The client's keep-alive thread re-subscribes (Tango checks every 10 s); a move shows events flow.
        deadline = time.monotonic() + 45
        moved = False
        while time.monotonic() < deadline:
            with lock:
                resumed = [v for t, v in values if t > restarted]
            if moved and len(resumed) >= 5:
                break
            if not moved:
                try:
                    proxy.write_attribute("z", 0.3)
                    moved = True
                except tango.DevFailed:
                    pass
            elif proxy.state() == ON:
                proxy.write_attribute("z", 0.0 if proxy.read_attribute("z").value > 0.15 else 0.3)
            time.sleep(0.2)
        with lock:
            resumed = [v for t, v in values if t > restarted]
        assert len(resumed) >= 5, f"{len(resumed)} events since the restart"
    finally:
        proxy.unsubscribe_event(sub)
    wait_state(proxy, [ON, FAULT])


OTHER_CLIENT = """
import sys, tango
d = tango.DeviceProxy("sim/hexapod/m3")
for what in ("write", "Stop"):
    try:
        d.write_attribute("z", 0.1) if what == "write" else d.Stop()
        print(what, "ok")
    except tango.DevFailed as e:
        print(what, e.args[0].reason)
"""


def test_a_tango_lock_is_the_json_ports_lock(daemons):
    proxy = tango.DeviceProxy("sim/hexapod/m3")
    assert wait_state(proxy, [ON, FAULT]) == ON
    client = JsonClient(daemons["m3"].json_port)
    try:
        proxy.lock()
        try:
            reply = client.request(op="write", attr="z", value=0.2)
            assert not reply["ok"] and reply["error"]["reason"] == "LOCKED", reply
            assert "a Tango client (pid " in reply["error"]["desc"]
            reply = client.request(op="lock")
            assert not reply["ok"] and reply["error"]["reason"] == "LOCKED", reply
            assert client.request(op="command", name="Stop")["ok"]  # Stop passes a Tango lock
            other = subprocess.run([sys.executable, "-c", OTHER_CLIENT], capture_output=True, text=True, timeout=60,
                                   env=dict(os.environ))
            # Tango's own lock against another Tango client, Stop included (cppTango: docs/tango.md, Locks)
            assert other.stdout.split("\n")[:2] == ["write API_DeviceLocked", "Stop API_DeviceLocked"], other
            proxy.write_attribute("z", proxy.read_attribute("z").value + 0.05)  # the holder moves
            assert wait_state(proxy, [ON, FAULT]) == ON
        finally:
            proxy.unlock()
        reply = client.request(op="write", attr="z", value=proxy.read_attribute("z").value + 0.05)
        assert reply["ok"], reply
        assert wait_state(proxy, [ON, FAULT]) == ON
        assert client.request(op="lock")["ok"]
        with pytest.raises(tango.DevFailed) as e:
            proxy.lock()
        assert e.value.args[0].reason == "LOCKED"
        assert client.request(op="unlock")["ok"]
    finally:
        client.close()


def test_ranges_follow_the_frames_and_a_read_never_fails_on_a_write_limit(daemons):
    """With a database: psi's range follows a yawed user frame without the frame's ranges
    stored in the database, and a client's own min_value above the set point (stored,
    as Jive would) leaves the read of z working (cppTango checks the write value)."""
    m1 = tango.DeviceProxy("sim/hexapod/m1")
    before = list(m1.read_attribute("user_frame").value)
    z_config = m1.get_attribute_config("z")
    try:
        m1.write_attribute("user_frame", [0, 0, 0, 0, 0, 30])
        psi = m1.read_attribute("psi")
        assert psi.value == pytest.approx(-30, abs=1e-4) and psi.w_value == pytest.approx(-30, abs=1e-4)
        c = m1.get_attribute_config("psi")
        reach = json.loads(m1.command_inout("Reach", ""))["psi"]  # what is reachable: inside the range (issue 26)
        assert (float(c.min_value), float(c.max_value)) == pytest.approx(tuple(reach), abs=1e-6)
        assert -32 <= float(c.min_value) < float(c.max_value) <= -28
        stored = tango.Database().get_device_attribute_property("sim/hexapod/m1", ["psi"])["psi"]
        assert "min_value" not in stored and "max_value" not in stored, stored
        z_set = m1.read_attribute("z").w_value
        z_config.min_value = str(round(z_set + 1, 3))
        m1.set_attribute_config(z_config)
        z = m1.read_attribute("z")
        assert not z.has_failed and z.value == pytest.approx(z_set, abs=0.01)
    finally:
        z_config.min_value = "-40"
        m1.set_attribute_config(z_config)
        m1.write_attribute("user_frame", before)
    c = m1.get_attribute_config("psi")
    assert (float(c.min_value), float(c.max_value)) == (-2, 2)
