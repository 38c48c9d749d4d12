"""The Tango front end without a database, through PyTango against the real daemon:
attribute configuration, read and write, MOVING at once and ON at the end, qualities,
change events during a move, DevFailed reasons, CheckMove, Stop, Home, a FAULT and its
recovery, and the lock shared with a JSON client."""
import json
import os
import pathlib
import tempfile
import threading
import time

import pytest
import tango

from conftest import CONFIG, Daemon, JsonClient, wait_state

ON, MOVING, FAULT = tango.DevState.ON, tango.DevState.MOVING, tango.DevState.FAULT


def reason_of(excinfo):
    return excinfo.value.args[0].reason


def test_attributes_and_commands_come_from_the_schema(daemon, proxy):
    attrs = set(proxy.get_attribute_list())
    assert {"x", "y", "z", "theta", "phi", "psi", "position", "leg_lengths", "homed", "diagnostics", "State",
            "Status"} <= attrs
    z = proxy.get_attribute_config("z")
    assert z.unit == "mm" and z.format == "%.6f"
    assert z.writable == tango.AttrWriteType.READ_WRITE and z.data_type == tango.CmdArgType.DevDouble
    assert float(z.min_value) == -40 and float(z.max_value) == 40
    assert float(z.alarms.max_warning) == 36 and float(z.alarms.min_warning) == -36
    assert float(z.alarms.max_alarm) > 40 - 0.01
    assert float(z.events.ch_event.abs_change) == pytest.approx(0.001)  # the axis resolution, 1 um
    assert "vertical" in z.description
    theta = proxy.get_attribute_config("theta")
    assert theta.unit == "deg" and float(theta.max_value) == 2
    position = proxy.get_attribute_config("position")
    assert position.data_format == tango.AttrDataFormat.SPECTRUM and position.max_dim_x == 6
    assert proxy.get_attribute_config("homed").data_type == tango.CmdArgType.DevBoolean
    assert proxy.get_attribute_config("leg_lengths").writable == tango.AttrWriteType.READ
    commands = {c.cmd_name: c for c in proxy.command_list_query()}
    assert commands["MoveTo"].in_type == tango.CmdArgType.DevVarDoubleArray
    assert commands["MoveRelative"].in_type == tango.CmdArgType.DevVarDoubleArray
    assert commands["CheckMove"].out_type == tango.CmdArgType.DevVarStringArray
    assert commands["InjectFault"].in_type == tango.CmdArgType.DevString
    assert commands["Stop"].in_type == tango.CmdArgType.DevVoid
    assert commands["SetPivot"].in_type == tango.CmdArgType.DevVarDoubleArray
    json.loads(proxy.read_attribute("diagnostics").value)  # JSON text


def test_write_moves_at_once_and_ends_on(proxy):
    start = proxy.read_attribute("z").value
    target = round(start + 0.3, 3)
    t0 = time.monotonic()
    proxy.write_attribute("z", target)
    assert time.monotonic() - t0 < 1.0  # returns at once, well inside Tango's 3 s timeout
    assert proxy.state() == MOVING  # already MOVING when the write returned
    z = proxy.read_attribute("z")
    assert z.quality == tango.AttrQuality.ATTR_CHANGING and z.w_value == pytest.approx(target)
    assert wait_state(proxy, [ON, FAULT]) == ON, proxy.status()
    z = proxy.read_attribute("z")
    assert z.quality == tango.AttrQuality.ATTR_VALID
    assert z.value == pytest.approx(target, abs=0.002)
    assert proxy.read_attribute("position").value[2] == pytest.approx(target, abs=0.002)


def test_change_events_follow_a_move(proxy):
    events, states = [], []
    lock = threading.Lock()

    def on_z(event):
        if not event.err:
            with lock:
                events.append((event.attr_value.value, event.attr_value.quality))

    def on_state(event):
        if not event.err:
            with lock:
                states.append(event.attr_value.value)

    z_id = proxy.subscribe_event("z", tango.EventType.CHANGE_EVENT, on_z)
    s_id = proxy.subscribe_event("State", tango.EventType.CHANGE_EVENT, on_state)
    try:
        start = proxy.read_attribute("z").value
        target = round(start + 0.5, 3)
        proxy.MoveTo([proxy.read_attribute(a).w_value if a != "z" else target
                      for a in ("x", "y", "z", "theta", "phi", "psi")])
        assert wait_state(proxy, [ON, FAULT]) == ON, proxy.status()
        deadline = time.monotonic() + 3
        while time.monotonic() < deadline:  # the last events are on their way
            with lock:
                if events and events[-1][1] == tango.AttrQuality.ATTR_VALID and states and states[-1] == ON:
                    break
            time.sleep(0.05)
    finally:
        proxy.unsubscribe_event(z_id)
        proxy.unsubscribe_event(s_id)
    with lock:
        moving = [v for v, q in events if q == tango.AttrQuality.ATTR_CHANGING]
        assert len(moving) >= 20, events  # the move is ~0.3 s at time scale 4: events at the estimate rate
        assert all(b >= a - 0.002 for a, b in zip(moving, moving[1:]))  # following the move upward
        assert events[-1][1] == tango.AttrQuality.ATTR_VALID
        assert events[-1][0] == pytest.approx(target, abs=0.002)
        assert MOVING in states and states[-1] == ON


def test_errors_are_devfailed_with_the_daemons_reason(proxy):
    with pytest.raises(tango.DevFailed) as e:
        proxy.MoveTo([0, 0, 100, 0, 0, 0])
    assert reason_of(e) == "OUT_OF_RANGE"
    assert "z = 100 mm is above the maximum 40 mm" in e.value.args[0].desc
    with pytest.raises(tango.DevFailed) as e:
        proxy.MoveTo([0, 0, 1])
    assert reason_of(e) == "INVALID_VALUE"
    with pytest.raises(tango.DevFailed) as e:
        proxy.InjectFault("not json")
    assert reason_of(e) == "INVALID_VALUE"
    with pytest.raises(tango.DevFailed) as e:  # Tango checks max_value itself, before the daemon
        proxy.write_attribute("z", 100.0)
    assert reason_of(e) == "API_WAttrOutsideLimit"
    with pytest.raises(tango.DevFailed) as e:
        proxy.write_attribute("pivot", [3000.0, 0.0, 0.0])
    assert reason_of(e) == "OUT_OF_RANGE" and "beyond 2000 mm" in e.value.args[0].desc
    assert proxy.state() == ON


def test_check_move_answers_reasons(proxy):
    assert list(proxy.CheckMove([0, 0, 1, 0, 0, 0]) or []) == []
    reasons = list(proxy.CheckMove([0, 0, 100, 0, 0, 0]))
    assert "z = 100 mm is above the maximum 40 mm" in reasons
    assert any("stroke maximum" in r for r in reasons)
    assert proxy.state() == ON


def test_stop_during_a_move(proxy):
    start = proxy.read_attribute("z").value
    target = start + 4.0
    proxy.MoveRelative([0, 0, 4.0, 0, 0, 0])
    assert proxy.state() == MOVING
    time.sleep(0.3)
    assert proxy.Stop() == "stopping"
    assert wait_state(proxy, [ON, FAULT], timeout=10) == ON, proxy.status()
    z = proxy.read_attribute("z").value
    assert start < z < target - 0.5
    assert proxy.read_attribute("z").w_value == pytest.approx(z, abs=0.002)  # set point = measured pose


def test_qualities_warning_and_alarm_bands(proxy):
    proxy.write_attribute("z", 37.0)  # above max_warning 36
    assert wait_state(proxy, [ON, FAULT], timeout=30) == ON, proxy.status()
    assert proxy.read_attribute("z").quality == tango.AttrQuality.ATTR_WARNING
    proxy.write_attribute("z", 0.0)
    assert wait_state(proxy, [ON, FAULT], timeout=30) == ON, proxy.status()
    assert proxy.read_attribute("z").quality == tango.AttrQuality.ATTR_VALID


def test_fault_and_recovery(proxy):
    proxy.InjectFault(json.dumps({"leg": 1, "fault": "stall"}))
    proxy.MoveRelative([0, 0, 1.0, 0, 0, 0])
    assert wait_state(proxy, [FAULT, ON], timeout=20) == FAULT
    assert "leg 1" in proxy.status()
    with pytest.raises(tango.DevFailed) as e:
        proxy.MoveRelative([0, 0, 0.1, 0, 0, 0])
    assert reason_of(e) == "NOT_ALLOWED"
    proxy.InjectFault(json.dumps({"leg": 1, "fault": "clear"}))
    proxy.Init()  # the device's Init: reconnects the drive and clears the fault whose cause is gone
    state = wait_state(proxy, [ON, tango.DevState.STANDBY], timeout=10)
    if state == tango.DevState.STANDBY:  # the platform counts as not homed after a stalled leg
        proxy.Home()
        assert proxy.state() == MOVING
        state = wait_state(proxy, [ON, FAULT], timeout=120)
    assert state == ON, proxy.status()
    proxy.MoveRelative([0, 0, 0.1, 0, 0, 0])
    assert wait_state(proxy, [ON, FAULT]) == ON, proxy.status()


def test_a_json_clients_lock_holds_tango_back(daemon, proxy):
    """The JSON port's lock refuses Tango writes and moving commands; Stop passes. (A Tango
    client's own lock() needs a database: tests/server/tango/test_tango_db.py.)"""
    client = JsonClient(daemon.json_port)
    try:
        assert client.request(op="lock")["ok"]
        with pytest.raises(tango.DevFailed) as e:
            proxy.write_attribute("z", proxy.read_attribute("z").value + 0.1)
        assert reason_of(e) == "LOCKED" and "Stop and Abort are still accepted" in e.value.args[0].desc
        with pytest.raises(tango.DevFailed) as e:
            proxy.MoveRelative([0, 0, 0.1, 0, 0, 0])
        assert reason_of(e) == "LOCKED"
        with pytest.raises(tango.DevFailed) as e:  # cppTango's client locks through the database only
            proxy.lock()
        assert reason_of(e) == "API_NonDatabaseDevice"
        assert proxy.Stop() == "nothing to stop: the platform was at rest"  # Stop passes any lock
        assert list(proxy.CheckMove([0, 0, 1, 0, 0, 0]) or []) == []  # questions too
        assert proxy.state() == ON
        assert client.request(op="unlock")["ok"]
        proxy.write_attribute("z", proxy.read_attribute("z").value + 0.05)
        assert wait_state(proxy, [ON, FAULT]) == ON
    finally:
        client.close()


def test_home_from_not_homed():
    with tempfile.TemporaryDirectory(prefix="hexapodd-tango-home-") as tmp:
        config = f"{tmp}/hexapodd.json"
        with open(CONFIG) as f:
            c = json.load(f)
        c["devices"][0]["hexapod"] = str(__import__("pathlib").Path(CONFIG).parent / c["devices"][0]["hexapod"])
        c["devices"][0]["drive"]["start_homed"] = False
        with open(config, "w") as f:
            json.dump(c, f)
        d = Daemon(tmp, extra=["--time-scale", "20"], config=config)
        try:
            p = d.proxy()
            assert p.state() == tango.DevState.STANDBY
            assert p.read_attribute("homed").value is False
            assert p.read_attribute("z").quality == tango.AttrQuality.ATTR_INVALID  # positions unknown
            with pytest.raises(tango.DevFailed) as e:
                p.MoveTo([0, 0, 1, 0, 0, 0])
            assert reason_of(e) == "NOT_HOMED"
            t0 = time.monotonic()
            p.Home()
            assert time.monotonic() - t0 < 1.0 and p.state() == MOVING
            assert wait_state(p, [ON, FAULT], timeout=120) == ON, p.status()
            assert p.read_attribute("homed").value is True
            assert p.read_attribute("z").quality == tango.AttrQuality.ATTR_VALID
        finally:
            assert d.stop() == 0, d.stderr_text()


def doc_tables(proxy):
    """docs/tango.md's attribute and command tables, from what the Tango device serves."""
    rows = ["| attribute | Tango type | access | unit | range (min_value..max_value) | abs_change | description |",
            "|---|---|---|---|---|---|---|"]
    for name in proxy.get_attribute_list():
        c = proxy.get_attribute_config(name)
        kind = str(tango.CmdArgType.values[c.data_type]).split(".")[-1]
        if c.data_format == tango.AttrDataFormat.SPECTRUM:
            kind += f"[{c.max_dim_x}]"
        access = "read-write" if c.writable == tango.AttrWriteType.READ_WRITE else "read"
        span = "" if c.min_value == "Not specified" else f"{c.min_value}..{c.max_value}"
        change = c.events.ch_event.abs_change
        change = "" if change == "Not specified" else change
        unit = "" if c.unit in ("No unit", "") else c.unit
        desc = c.description if c.description != "No description" else ""
        rows.append(f"| `{name}` | {kind} | {access} | {unit} | {span} | {change} | {desc} |")
    rows += ["", "| command | argument | result |", "|---|---|---|"]
    for c in proxy.command_list_query():
        def described(kind, desc):
            kind = str(kind).split(".")[-1]
            return kind if desc in ("Uninitialised", "", "void") else f"{kind}: {desc}"
        rows.append(f"| `{c.cmd_name}` | {described(c.in_type, c.in_type_desc)} | {described(c.out_type, c.out_type_desc)} |")
    return "\n".join(rows)


def test_docs_list_every_attribute_and_command(proxy):
    """docs/tango.md's tables are what the device serves; HEXAPOD_UPDATE_DOCS=1 rewrites them."""
    import os
    import pathlib
    doc = pathlib.Path(os.environ.get("HEXAPOD_SOURCE_DIR", pathlib.Path(__file__).parents[3])) / "docs" / "tango.md"
    begin, end = "<!-- generated by tests/server/tango/test_tango_nodb.py: begin -->", "<!-- generated: end -->"
    text = doc.read_text()
    head, rest = text.split(begin)
    _, tail = rest.split(end)
    tables = doc_tables(proxy)
    if os.environ.get("HEXAPOD_UPDATE_DOCS") == "1":
        doc.write_text(head + begin + "\n" + tables + "\n" + end + tail)
    assert rest.split(end)[0].strip() == tables.strip(), "docs/tango.md is stale: rerun with HEXAPOD_UPDATE_DOCS=1"


def test_polling_works_for_clients_that_poll(proxy):
    proxy.poll_attribute("estimate_rate", 100)
    try:
        deadline = time.monotonic() + 5
        history = []
        while time.monotonic() < deadline and len(history) < 3:
            time.sleep(0.2)
            history = proxy.attribute_history("estimate_rate", 3)
        assert len(history) == 3 and all(h.value > 100 for h in history)
    finally:
        proxy.stop_poll_attribute("estimate_rate")


def listening_sockets(pid):
    """The TCP sockets the process listens on, as (address, port)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as f:
            for line in f.readlines()[1:]:
                fields = line.split()
                if fields[3] == "0A" and fields[9] in inodes:  # LISTEN
                    address, port = fields[1].split(":")
                    found.append((address, int(port, 16)))
    return found


def test_every_port_listens_on_loopback(daemon, proxy):
    """The JSON port, the ORB endpoint and Tango's ZMQ heartbeat and event sockets: 127.0.0.1 only."""
    sub = proxy.subscribe_event("State", tango.EventType.CHANGE_EVENT, lambda e: None)  # opens the event socket
    try:
        sockets = listening_sockets(daemon.proc.pid)
    finally:
        proxy.unsubscribe_event(sub)
    ports = {port for _, port in sockets}
    assert daemon.json_port in ports and daemon.tango_port in ports, sockets
    assert len(ports) >= 4, sockets  # and the two ZMQ sockets
    assert all(address == "0100007F" for address, _ in sockets), sockets  # 127.0.0.1, nothing on all interfaces


def test_the_tango_address_must_be_an_ip_literal(tmp_path):
    with open(CONFIG) as f:
        config = json.load(f)
    config["devices"][0]["hexapod"] = str(pathlib.Path(CONFIG).parent / config["devices"][0]["hexapod"])
    config["server"]["tango"] = {"port": 10000, "address": "localhost"}
    (tmp_path / "hexapodd.json").write_text(json.dumps(config))
    from conftest import HEXAPODD
    import subprocess
    out = subprocess.run([HEXAPODD, "--config", str(tmp_path / "hexapodd.json"), "--port", "0", "--state-dir",
                          str(tmp_path)], capture_output=True, text=True, timeout=30)
    assert out.returncode == 2
    assert "server.tango.address: must be an IPv4 literal" in out.stderr, out.stderr


def test_rows_added_to_the_schema_later_need_no_tango_code(proxy):
    """SavePosition, Reach, positions (issue 16's rows) over Tango, as generated."""
    assert proxy.SavePosition("tango_p1")  # text that is not JSON: the name
    assert "tango_p1" in json.loads(proxy.read_attribute("positions").value)
    reach = json.loads(proxy.Reach(""))  # no argument
    assert reach["z"][0] < 0 < reach["z"][1]
    proxy.DeletePosition('"tango_p1"')  # or JSON text
    assert "tango_p1" not in json.loads(proxy.read_attribute("positions").value)


def test_fly_scan_through_tango(proxy):
    """FlyScan, Record, RecordedData, fly_scan and recorder (issue 18) over Tango, as generated."""
    commands = {c.cmd_name: c for c in proxy.command_list_query()}
    for name in ("FlyScan", "Record", "RecordedData"):
        assert commands[name].in_type == tango.CmdArgType.DevString, name  # JSON text
    assert {"fly_scan", "recorder"} <= set(proxy.get_attribute_list())
    assert wait_state(proxy, [ON, FAULT]) == ON, proxy.status()
    reply = json.loads(proxy.command_inout("FlyScan", json.dumps({"axes": {"z": [0.1, 0.6]}, "intervals": 40,
                                                                   "time": 0.05})))
    assert reply["line_duration_s"] > 2.0 and reply["run_up"]["z"] > 0, reply
    assert wait_state(proxy, [ON, FAULT]) == ON, proxy.status()
    fly = json.loads(proxy.read_attribute("fly_scan").value)
    assert fly["state"] == "done", fly
    assert fly["columns"] == ["time", "x", "y", "z", "theta", "phi", "psi"]
    assert len(fly["rows"]) == 41
    for k, row in enumerate(fly["rows"]):
        assert row[3] == pytest.approx(0.1 + 0.0125 * k, abs=1e-3)  # 1 um
        assert row[0] == pytest.approx(0.05 * k, abs=1e-3)
    recorded = fly["recorded"]
    data = json.loads(proxy.RecordedData(json.dumps({"from": recorded["from"], "to": recorded["to"], "every": 10})))
    assert data["columns"][:3] == ["time", "plan_time", "x"] and len(data["rows"]) >= 2
    assert json.loads(proxy.read_attribute("recorder").value)["rows"] > 0
