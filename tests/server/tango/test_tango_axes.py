"""The Tango front end as Sardana drives a hexapod (issue 26): a motor per axis, each
written on its own attribute a few ms after the other, a motor group's write_attributes,
a state poll per point, limits taken from the attribute configuration and its
ATTR_CONF_EVENT, per-axis qualities, and the `moving` (bool[6]) and `defer` attributes.
Through PyTango against the real daemon on the simulator (time scale 10); every wait is
bounded."""
import json
import threading
import time

import pytest
import tango

from conftest import wait_state

ON, MOVING, FAULT = tango.DevState.ON, tango.DevState.MOVING, tango.DevState.FAULT
AXES = ("x", "y", "z", "theta", "phi", "psi")
VALID, CHANGING = tango.AttrQuality.ATTR_VALID, tango.AttrQuality.ATTR_CHANGING
RESOLUTION = 1e-3  # mm: the axes' resolution (their abs_change), as a Sardana motor rounds


def static_thresholds(proxy):
    """The supervisor's static thresholds per axis, in mm and deg (the attribute has um and urad)."""
    pose = json.loads(proxy.read_attribute("thresholds").value)["static"]["pose_um_urad"]
    return {a: pose[i] * (1e-3 if i < 3 else 1e-6 * 57.29577951308232) for i, a in enumerate(AXES)}


def supervisor_counts(proxy):
    """(moves, retargets) the supervisor has counted (diagnostics.supervisor)."""
    supervisor = json.loads(proxy.read_attribute("diagnostics").value)["supervisor"]
    return supervisor["moves"], supervisor["retargets"]


def reach(proxy):
    return json.loads(proxy.Reach(""))


def limits_of(proxy, axis):
    c = proxy.get_attribute_config(axis)
    return float(c.min_value), float(c.max_value)


def go_to(proxy, **axes):
    """Moves the given axes (MoveTo from the set point) and waits for ON."""
    target = [axes.get(a, proxy.read_attribute(a).w_value) for a in AXES]
    proxy.MoveTo(target)
    assert wait_state(proxy, [ON, FAULT]) == ON, proxy.status()


@pytest.fixture
def at_home(proxy):
    go_to(proxy, x=0, y=0, z=0, theta=0, phi=0, psi=0)
    yield proxy
    if proxy.state() == MOVING:
        proxy.Stop()
        wait_state(proxy, [ON, FAULT])
    proxy.write_attribute("defer", False)
    proxy.write_attribute("user_limits", "{}")
    assert wait_state(proxy, [ON, FAULT]) == ON, proxy.status()


def test_an_a2scan_of_per_axis_writes_reaches_both_axes_at_every_point(at_home):
    """Sardana's a2scan x 0 0.5 y 0 0.25 5: per point the motors' StartOne write x, then
    y (separate write_attribute calls, as two Tango motors), then the scan polls State
    until ON. Before issue 26 y was refused (NOT_ALLOWED, a move in progress) at all 6."""
    proxy = at_home
    thresholds = static_thresholds(proxy)
    points = [(round(0.1 * k, 3), round(0.05 * k, 3)) for k in range(6)]
    reached = []
    for x, y in points:
        proxy.write_attribute("x", x)
        proxy.write_attribute("y", y)  # raises DevFailed if refused
        assert wait_state(proxy, [ON, FAULT], timeout=20) == ON, proxy.status()
        reached.append((proxy.read_attribute("x").value, proxy.read_attribute("y").value))
    for (x, y), (rx, ry) in zip(points, reached):
        assert abs(rx - x) <= thresholds["x"], (points, reached)
        assert abs(ry - y) <= thresholds["y"], (points, reached)


def test_write_attributes_of_two_axes_ends_at_both(at_home):
    """A motor group's StartAll as one request: Tango writes x and y in turn (µs apart,
    so they join one merge window; a y that came after the window closed would retarget
    the move and end there all the same, which is all this asserts)."""
    proxy = at_home
    thresholds = static_thresholds(proxy)
    proxy.write_attributes([("x", 0.3), ("y", -0.2)])  # raises DevFailed if y is refused
    assert wait_state(proxy, [ON, FAULT], timeout=20) == ON, proxy.status()
    assert proxy.read_attribute("x").value == pytest.approx(0.3, abs=thresholds["x"])
    assert proxy.read_attribute("y").value == pytest.approx(-0.2, abs=thresholds["y"])
    assert proxy.read_attribute("x").w_value == pytest.approx(0.3, abs=RESOLUTION)
    assert proxy.read_attribute("y").w_value == pytest.approx(-0.2, abs=RESOLUTION)


class ConfEvents:
    """ATTR_CONF_EVENTs of one attribute: (min_value, max_value) as they arrive."""

    def __init__(self, proxy, attr):
        self.proxy, self.attr = proxy, attr
        self.lock = threading.Lock()
        self.ranges = []
        self.id = proxy.subscribe_event(attr, tango.EventType.ATTR_CONF_EVENT, self.on_event)

    def on_event(self, event):
        if event.err or event.attr_conf is None:
            return
        with self.lock:
            self.ranges.append((float(event.attr_conf.min_value), float(event.attr_conf.max_value)))

    def wait_for(self, expected, tolerance, timeout=5.0):
        """The first range after those seen already that matches `expected`; None if none in `timeout` s."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                for lo, hi in self.ranges:
                    if abs(lo - expected[0]) <= tolerance and abs(hi - expected[1]) <= tolerance:
                        return lo, hi
            time.sleep(0.02)
        return None

    def clear(self):
        with self.lock:
            self.ranges.clear()

    def close(self):
        self.proxy.unsubscribe_event(self.id)


def test_limits_follow_the_pose_through_attr_conf_events(at_home):
    """A Sardana motor takes its limits from min_value/max_value and follows them through
    ATTR_CONF_EVENT: after z moves up to 38 mm, theta's reachable interval (what Reach
    says: the legs leave it less room there) arrives as theta's new min_value/max_value,
    the set value inside it; user limits arrive the same way."""
    proxy = at_home
    resolution = float(proxy.get_attribute_config("theta").events.ch_event.abs_change)  # 1 urad in deg
    before = reach(proxy)["theta"]
    assert limits_of(proxy, "theta") == pytest.approx(before, abs=resolution)
    events = ConfEvents(proxy, "theta")
    try:
        proxy.write_attribute("z", 38.0)
        assert wait_state(proxy, [ON, FAULT], timeout=20) == ON, proxy.status()
        after = reach(proxy)["theta"]
        assert after[1] < before[1] - 100 * resolution, (before, after)  # else the test would prove nothing
        assert events.wait_for(after, resolution) is not None, (after, events.ranges)
        lo, hi = limits_of(proxy, "theta")
        assert (lo, hi) == pytest.approx(after, abs=resolution)
        theta = proxy.read_attribute("theta")  # a read never fails on a limit that moved
        assert not theta.has_failed and lo <= theta.w_value <= hi
        # User limits inside the reach: the reach is theirs, published the same way.
        proxy.write_attribute("user_limits", json.dumps({"theta": [-0.5, 0.25]}))
        assert reach(proxy)["theta"] == pytest.approx([-0.5, 0.25], abs=resolution)
        assert events.wait_for((-0.5, 0.25), resolution) is not None, events.ranges
        events.clear()  # the reach of before the user limits comes again
        proxy.write_attribute("user_limits", "{}")
        assert events.wait_for(after, resolution) is not None, events.ranges
    finally:
        events.close()
    # As a motor's limits are read once its State poll says ON: those of the pose reached
    # (the event thread's next round would be ms too late for a client that reads at once).
    for z in (39.0, 38.0, 39.0, 38.0, 39.0, 0.0):
        proxy.write_attribute("z", z)
        assert wait_state(proxy, [ON, FAULT], timeout=20) == ON, proxy.status()
        assert limits_of(proxy, "theta") == pytest.approx(reach(proxy)["theta"], abs=resolution), z


def test_only_the_moving_axis_reads_changing(at_home):
    """A per-axis client shows only z as moving during a z move: x reads VALID."""
    proxy = at_home
    proxy.write_attribute("z", 3.0)
    assert proxy.state() == MOVING
    seen = []
    deadline = time.monotonic() + 20
    while proxy.state() == MOVING and time.monotonic() < deadline:
        x, z = proxy.read_attributes(["x", "z"])
        moving = list(proxy.read_attribute("moving").value)
        seen.append((x.quality, z.quality, moving))
        time.sleep(0.02)
    assert wait_state(proxy, [ON, FAULT]) == ON, proxy.status()
    during = [s for s in seen if s[1] == CHANGING]
    assert len(during) >= 3, seen  # the move lasts ~0.4 s at time scale 10
    assert all(xq == VALID for xq, _, _ in during), seen
    z_only, at_rest = [False, False, True, False, False, False], [False] * 6
    assert all(m in (z_only, at_rest) for _, _, m in during), seen  # at rest: the move ended between the reads
    assert sum(m == z_only for _, _, m in during) >= 3, seen
    x, z = proxy.read_attributes(["x", "z"])
    assert x.quality == VALID and z.quality == VALID
    assert list(proxy.read_attribute("moving").value) == [False] * 6


def test_moving_and_defer_over_tango(at_home):
    """`moving` is a DevBoolean spectrum of 6 (read and change events); with `defer` true
    writes of x and y move nothing and only set the pending target; writing defer false
    moves both in one move (both read moving together)."""
    proxy = at_home
    thresholds = static_thresholds(proxy)
    c = proxy.get_attribute_config("moving")
    assert c.data_type == tango.CmdArgType.DevBoolean and c.data_format == tango.AttrDataFormat.SPECTRUM
    assert c.max_dim_x == 6 and c.writable == tango.AttrWriteType.READ
    assert proxy.get_attribute_config("defer").data_type == tango.CmdArgType.DevBoolean
    assert proxy.get_attribute_config("defer").writable == tango.AttrWriteType.READ_WRITE
    assert list(proxy.read_attribute("moving").value) == [False] * 6

    pushed, lock = [], threading.Lock()

    def on_moving(event):
        if not event.err:
            with lock:
                pushed.append(list(event.attr_value.value))

    sub = proxy.subscribe_event("moving", tango.EventType.CHANGE_EVENT, on_moving)
    try:
        x0, y0 = proxy.read_attribute("x").value, proxy.read_attribute("y").value
        proxy.write_attribute("defer", True)
        assert proxy.read_attribute("defer").value is True
        proxy.write_attribute("x", 0.4)
        proxy.write_attribute("y", 0.2)
        time.sleep(0.3)  # a move would be under way by now
        assert proxy.state() == ON
        assert proxy.read_attribute("x").value == pytest.approx(x0, abs=thresholds["x"])
        assert proxy.read_attribute("y").value == pytest.approx(y0, abs=thresholds["y"])
        pending = list(proxy.read_attribute("pending_target").value)
        assert pending[:2] == pytest.approx([0.4, 0.2], abs=RESOLUTION)
        assert list(proxy.read_attribute("moving").value) == [False] * 6

        moves, retargets = supervisor_counts(proxy)
        proxy.write_attribute("defer", False)
        assert proxy.state() == MOVING
        both = False
        deadline = time.monotonic() + 20
        while proxy.state() == MOVING and time.monotonic() < deadline:
            moving = list(proxy.read_attribute("moving").value)
            both = both or moving[:2] == [True, True]
            time.sleep(0.01)
        assert wait_state(proxy, [ON, FAULT]) == ON, proxy.status()
        assert both, "x and y never moved together"
        assert supervisor_counts(proxy) == (moves + 1, retargets)  # one move, no retarget
        assert proxy.read_attribute("x").value == pytest.approx(0.4, abs=thresholds["x"])
        assert proxy.read_attribute("y").value == pytest.approx(0.2, abs=thresholds["y"])
        deadline = time.monotonic() + 3
        while time.monotonic() < deadline:  # the last event is on its way
            with lock:
                if pushed and pushed[-1] == [False] * 6 and any(p[:2] == [True, True] for p in pushed):
                    break
            time.sleep(0.02)
    finally:
        proxy.unsubscribe_event(sub)
    with lock:
        assert any(p[:2] == [True, True] for p in pushed), pushed
        assert pushed[-1] == [False] * 6, pushed
