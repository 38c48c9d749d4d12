"""The Tango front end in user and object frames, and change events kept for a minute,
without a database, through PyTango against the real daemon (issue 24, items 10 and 11).

In a frame the axes are the user frame's, so Tango's ranges (min_value/max_value) and
bands (min/max_alarm, min/max_warning) must be too: cppTango checks the set point against
min_value/max_value on every read of a READ_WRITE attribute, and a set point outside
made the read, read_attributes and every change event fail. Without a database the
admin device's heartbeat channel was named differently from where the heartbeat is
published, and every subscription timed out 12 s after it began."""
import json
import threading
import time

import pytest
import tango

from conftest import wait_state

ON, MOVING, FAULT = tango.DevState.ON, tango.DevState.MOVING, tango.DevState.FAULT
AXES = ("x", "y", "z", "theta", "phi", "psi")
VALID = tango.AttrQuality.ATTR_VALID
NOT_SPECIFIED = "Not specified"


def reason_of(excinfo):
    return excinfo.value.args[0].reason


def reach(proxy, axis):
    """The axis' reachable interval from the set point (the device's Reach): what Tango's
    min_value/max_value publish (issue 26)."""
    return tuple(json.loads(proxy.command_inout("Reach", ""))[axis])


def limits(proxy, axis):
    c = proxy.get_attribute_config(axis)
    return (c.min_value, c.max_value, c.alarms.min_alarm, c.alarms.max_alarm, c.alarms.min_warning,
            c.alarms.max_warning)


@pytest.fixture
def frames(proxy):
    """The frames as they were, written back after the test."""
    before = {f: list(proxy.read_attribute(f).value) for f in ("user_frame", "object_frame")}
    yield before
    if proxy.state() == MOVING:
        proxy.Stop()
        wait_state(proxy, [ON])
    for f in ("user_frame", "object_frame"):
        proxy.write_attribute(f, before[f])


class Events:
    """Change events of one attribute: values, and errors with the time they came (s
    from the subscription)."""

    def __init__(self, proxy, attribute):
        self.lock = threading.Lock()
        self.values, self.errors, self.times = [], [], []
        self.t0 = time.monotonic()
        self.proxy = proxy
        self.id = proxy.subscribe_event(attribute, tango.EventType.CHANGE_EVENT, self.on_event)

    def on_event(self, event):
        with self.lock:
            now = time.monotonic() - self.t0
            if event.err:
                self.errors.append((round(now, 1), event.errors[0].reason))
            else:
                self.values.append((event.attr_value.value, event.attr_value.quality))
                self.times.append(now)

    def wait_for(self, predicate, timeout=5.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                if predicate(self.values):
                    return True
            time.sleep(0.05)
        return False

    def close(self):
        # PyTango 9.3 can crash unsubscribing from a channel it has given up on (the
        # failure this file tests for): leave that one to the end of the process.
        with self.lock:
            failed = any(reason == "API_EventTimeout" for _, reason in self.errors)
        if not failed:
            self.proxy.unsubscribe_event(self.id)


def move_axis(proxy, axis, value):
    proxy.write_attribute(axis, value)
    assert wait_state(proxy, [ON, FAULT]) == ON, proxy.status()


def test_every_axis_reads_in_a_rotated_user_frame(proxy, frames):
    proxy.write_attribute("user_frame", [0, 0, 0, 0, 0, 30])
    # At once after the write: the read refreshes Tango's ranges before the set point.
    psi = proxy.read_attribute("psi")
    assert psi.value == pytest.approx(-30, abs=1e-4) and psi.w_value == pytest.approx(-30, abs=1e-4)
    assert psi.quality == VALID  # the bands are the user frame's too: no false ALARM
    readings = proxy.read_attributes(list(AXES))
    assert all(not r.has_failed and r.value is not None for r in readings), readings
    # psi's range follows the frame (yaw about z turns only psi: a box); x and y mix
    # machine x and y (no box), so Tango has no bands of their own for them; z is as
    # before. min_value/max_value are what is reachable from the set point, inside.
    lo, hi, min_alarm, max_alarm, min_warning, max_warning = limits(proxy, "psi")
    assert (float(lo), float(hi)) == pytest.approx(reach(proxy, "psi"), abs=1e-6)
    assert -32 <= float(lo) < float(hi) <= -28
    assert float(min_alarm) < -32 < float(min_warning) < float(max_warning) < -28 < float(max_alarm)
    for axis in ("x", "y"):
        assert limits(proxy, axis)[2:] == (NOT_SPECIFIED,) * 4
        assert tuple(float(v) for v in limits(proxy, axis)[:2]) == pytest.approx(reach(proxy, axis), abs=1e-6)
    z_lo, z_hi = (float(v) for v in limits(proxy, "z")[:2])
    assert (z_lo, z_hi) == pytest.approx(reach(proxy, "z"), abs=1e-6) and -40 <= z_lo < z_hi <= 40

    events = Events(proxy, "psi")
    try:
        move_axis(proxy, "psi", -29.5)
        assert events.wait_for(lambda v: v and v[-1][1] == VALID and v[-1][0] == pytest.approx(-29.5, abs=1e-4))
    finally:
        events.close()
    assert events.errors == [] and len(events.values) >= 2

    with pytest.raises(tango.DevFailed) as e:  # outside the user frame's range: Tango refuses
        proxy.write_attribute("psi", -27.0)
    assert reason_of(e) == "API_WAttrOutsideLimit"
    with pytest.raises(tango.DevFailed) as e:  # beyond x's reach: Tango or the daemon refuses
        proxy.write_attribute("x", 50.0)
    assert reason_of(e) in ("API_WAttrOutsideLimit", "OUT_OF_RANGE")
    assert proxy.state() == ON

    # Back in the machine frame the machine's ranges and bands come back, alarms too.
    proxy.write_attribute("user_frame", [0, 0, 0, 0, 0, 0])
    proxy.read_attribute("x")
    x = limits(proxy, "x")
    assert [float(v) for v in x[2:]] == [pytest.approx(-10.001), pytest.approx(10.001), -9, 9]
    assert (float(x[0]), float(x[1])) == pytest.approx(reach(proxy, "x"), abs=1e-6)
    assert -10 <= float(x[0]) < float(x[1]) <= 10


def test_z_reads_in_a_shifted_object_frame(proxy, frames):
    proxy.write_attribute("user_frame", [0, 0, 0, 0, 0, 0])
    proxy.write_attribute("object_frame", [0, 0, 45, 0, 0, 0])
    z = proxy.read_attribute("z")
    assert z.value == pytest.approx(45, abs=0.002) and z.w_value == pytest.approx(45, abs=0.002)
    assert z.quality == VALID
    readings = proxy.read_attributes(list(AXES))
    assert all(not r.has_failed and r.value is not None for r in readings), readings
    lo, hi, min_alarm, max_alarm, min_warning, max_warning = limits(proxy, "z")
    assert (float(min_warning), float(max_warning)) == (9, 81)
    assert (float(lo), float(hi)) == pytest.approx(reach(proxy, "z"), abs=1e-6) and 5 <= float(lo) < float(hi) <= 85
    assert float(min_alarm) < 5 and float(max_alarm) > 85

    events = Events(proxy, "z")
    try:
        move_axis(proxy, "z", 45.5)
        assert events.wait_for(lambda v: v and v[-1][1] == VALID and v[-1][0] == pytest.approx(45.5, abs=0.002))
    finally:
        events.close()
    assert events.errors == [] and len(events.values) >= 2


def test_a_clients_attribute_configuration_is_refused_not_fatal(proxy):
    """cppTango 9.3.4 stores a client's set_attribute_config in the database, which -nodb
    has not: the daemon died of a segmentation fault (mid-move as well)."""
    config = proxy.get_attribute_config("z")
    config.min_value = "1"
    with pytest.raises(tango.DevFailed) as e:
        proxy.set_attribute_config(config)
    assert reason_of(e) == "NOT_ALLOWED" and "without a Tango database" in e.value.args[0].desc
    assert proxy.state() == ON
    assert float(proxy.get_attribute_config("z").min_value) == -40
    assert not proxy.read_attribute("z").has_failed


def test_change_events_go_on_for_a_minute_without_a_database(proxy):
    """cppTango's client gives up a channel 10 s without a heartbeat (API_EventTimeout,
    12 s after the subscription here before the fix): a subscription kept 60 s across
    moves every 5 s receives events after each of them and no error."""
    start = proxy.read_attribute("z").w_value
    events = Events(proxy, "z")
    moved_at = []
    try:
        for step in range(12):
            target = round(start + (0.2 if step % 2 == 0 else 0.0), 3)
            t = time.monotonic() - events.t0
            proxy.write_attribute("z", target)
            moved_at.append(t)
            assert events.wait_for(lambda v: v and v[-1][1] == VALID and v[-1][0] == pytest.approx(target, abs=0.002),
                                   timeout=4.5), (step, events.errors)
            time.sleep(max(0.0, (step + 1) * 5.0 - (time.monotonic() - events.t0)))
        elapsed = time.monotonic() - events.t0
    finally:
        events.close()
    assert elapsed >= 60
    assert events.errors == [], events.errors
    with events.lock:
        for t in moved_at:  # every move, the last ones too, was seen through events
            assert any(t <= s <= t + 4.5 for s in events.times), (t, events.times[-5:])
