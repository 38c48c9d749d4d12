"""hexapod_client against a real hexapodd on loopback.

HEXAPODD names the daemon's executable and HEXAPOD_CONFIG its configuration
(CTest sets both); HEXAPOD_TIME_SCALE (default 20) makes the simulated plant run
faster than the wall clock. Every wait is bounded.
"""

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from hexapod_client import (  # noqa: E402
    AXES,
    Client,
    FlyScanError,
    FlyScanResult,
    Hexapod,
    HexapodConnectionError,
    HexapodError,
    HexapodTimeout,
    MoveStatus,
)

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.abspath(os.path.join(HERE, "..", "..", ".."))
STATIC_LINEAR = 1e-3  # mm: the static threshold t1 of the thesis (spec/m3-hexapod.md)
STATIC_ANGULAR = 1e-6 * 57.29577951308232  # deg: 1 urad
WAIT = 60.0  # s, upper bound of any wait


# The clients read HEXAPOD_TOKEN: a token exported in the developer's shell must not change the tests.
os.environ.pop("HEXAPOD_TOKEN", None)


def start_daemon(state_dir, config=None):
    """hexapodd on an ephemeral loopback port (its configuration: `config`, else
    HEXAPOD_CONFIG, else config/hexapodd.json); (process, port)."""
    program = os.environ.get("HEXAPODD", os.path.join(SOURCE, "build", "server", "hexapodd"))
    if config is None:
        config = os.environ.get("HEXAPOD_CONFIG", os.path.join(SOURCE, "config", "hexapodd.json"))
    if not os.access(program, os.X_OK):
        raise unittest.SkipTest(f"no hexapodd at {program} (set HEXAPODD)")
    log = open(os.path.join(state_dir, "hexapodd.log"), "wb")
    process = subprocess.Popen(
        [program, "--config", config, "--port", "0", "--state-dir", state_dir,
         "--time-scale", os.environ.get("HEXAPOD_TIME_SCALE", "20")],
        stdout=subprocess.PIPE, stderr=log)
    log.close()
    deadline = time.monotonic() + 30
    line = b""
    while time.monotonic() < deadline and b"listening on" not in line:
        line = process.stdout.readline()
        if not line and process.poll() is not None:
            break
    if b"listening on" not in line:
        process.kill()
        raise RuntimeError(f"hexapodd did not start; see {state_dir}/hexapodd.log")
    port = int(line.decode().rsplit(":", 1)[1])
    return process, port


def setUpModule():
    global DAEMON, PORT, STATE_DIR
    STATE_DIR = tempfile.mkdtemp(prefix="hexapod_client_test_")
    DAEMON, PORT = start_daemon(STATE_DIR)


def stop_daemon(process):
    process.terminate()
    try:
        process.wait(timeout=15)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
    process.stdout.close()


def tearDownModule():
    stop_daemon(DAEMON)
    shutil.rmtree(STATE_DIR, ignore_errors=True)


class ClientTest(unittest.TestCase):
    def setUp(self):
        self.client = Client("127.0.0.1", PORT, timeout=10)
        self.addCleanup(self.client.close)
        self.client.wait_until_idle(WAIT)

    def test_reads_the_home_pose_and_the_state(self):
        self.client.move_to(wait=True, timeout=WAIT, x=0, y=0, z=0, theta=0, phi=0, psi=0)
        readings = self.client.read("z", "leg_lengths", "State", "homed")
        self.assertAlmostEqual(readings["z"].value, 0.0, delta=STATIC_LINEAR)
        self.assertEqual(readings["z"].quality, "VALID")
        self.assertEqual(readings["z"].w_value, 0.0)
        self.assertGreater(readings["z"].time, 1.7e9)
        # Home: every leg 754 mm long at zero motor position (spec: "leg length at zero").
        self.assertEqual(len(readings["leg_lengths"].value), 6)
        for length in readings["leg_lengths"].value:
            self.assertAlmostEqual(length, 754.0, delta=2e-3)
        self.assertEqual(readings["State"].value, "ON")
        self.assertIs(readings["homed"].value, True)
        self.assertEqual(self.client.state(), "ON")
        everything = self.client.read()
        for axis in AXES:
            self.assertIn(axis, everything)

    def test_moves_and_reads_back_within_the_static_thresholds(self):
        plan = self.client.move_to(z=0.25, x=-0.1)
        self.assertIsInstance(plan, dict)
        self.assertIn(self.client.state(), ("MOVING", "ON"))
        self.assertEqual(self.client.wait_until_idle(WAIT), "ON")
        position = self.client.position()
        self.assertAlmostEqual(position["z"], 0.25, delta=STATIC_LINEAR)
        self.assertAlmostEqual(position["x"], -0.1, delta=STATIC_LINEAR)
        self.client.move_relative(wait=True, timeout=WAIT, z=-0.05)
        self.assertAlmostEqual(self.client.read_value("z"), 0.20, delta=STATIC_LINEAR)
        move = self.client.read_value("move")
        self.assertTrue(move["result"].startswith("move complete"), move)
        self.client.write("theta", 0.01)
        self.client.wait_until_idle(WAIT)
        self.assertAlmostEqual(self.client.read_value("theta"), 0.01, delta=STATIC_ANGULAR)

    def test_refusals_carry_the_daemons_reason(self):
        with self.assertRaises(HexapodError) as refused:
            self.client.move_to(z=100)
        self.assertEqual(refused.exception.reason, "OUT_OF_RANGE")
        self.assertIn("40 mm", refused.exception.desc)
        self.assertIn("OUT_OF_RANGE", str(refused.exception))
        with self.assertRaises(HexapodError) as unknown:
            self.client.read("no_such_attribute")
        self.assertEqual(unknown.exception.reason, "UNKNOWN_ATTRIBUTE")
        with self.assertRaises(HexapodError) as read_only:
            self.client.write("leg_lengths", [1, 2, 3, 4, 5, 6])
        self.assertEqual(read_only.exception.reason, "READ_ONLY")
        with self.assertRaises(HexapodError) as bad:
            self.client.command("NoSuchCommand")
        self.assertEqual(bad.exception.reason, "UNKNOWN_COMMAND")
        check = self.client.check_move(z=100)
        self.assertFalse(check["reachable"])
        self.assertTrue(any("z" in reason for reason in check["reasons"]))
        check = self.client.check_move(z=0.1)
        self.assertTrue(check["reachable"])
        self.assertGreater(check["duration_s"], 0)
        # The device is unchanged after all of that.
        self.assertEqual(self.client.state(), "ON")

    def test_a_move_while_moving_retargets_it_and_home_is_not_allowed(self):
        self.client.move_to(wait=True, timeout=WAIT, z=0)
        self.client.move_to(z=3.0)
        try:
            reply = self.client.move_to(z=0.5)
            self.assertIn("retargeting", reply["message"])
            with self.assertRaises(HexapodError) as busy:
                self.client.command("Home")
            self.assertEqual(busy.exception.reason, "NOT_ALLOWED")
            self.assertEqual(self.client.wait_until_idle(WAIT), "ON")
            self.assertAlmostEqual(self.client.read_value("z"), 0.5, delta=2e-3)
        finally:
            self.client.stop()
            self.client.wait_until_idle(WAIT)

    def test_periodic_events_reach_a_callback(self):
        events = []
        arrived = threading.Event()

        def on_event(event):
            events.append(event)
            if len(events) >= 3:
                arrived.set()

        sub = self.client.subscribe("z", "periodic", period=0.05, callback=on_event)
        self.assertTrue(arrived.wait(WAIT))
        sub.close()
        self.assertTrue(sub.closed)
        self.assertGreaterEqual(len(events), 3)
        for event in events[:3]:
            self.assertEqual(event.kind, "periodic")
            self.assertEqual(event.attr, "z")
            self.assertEqual(event.sub, sub.id)
            self.assertIsInstance(event.value, float)
            self.assertIsNone(event.error)
        times = [event.time for event in events]
        self.assertEqual(times, sorted(times))

    def test_change_events_follow_a_move_through_an_iterator(self):
        self.client.move_to(wait=True, timeout=WAIT, z=0)
        values = []
        qualities = set()
        with self.client.subscribe(["z"], "change", abs_change=0.01) as sub:
            first = sub.get(timeout=WAIT)  # the value when subscribing
            self.assertAlmostEqual(first.value, 0.0, delta=STATIC_LINEAR)
            self.client.move_to(z=0.5)
            for event in sub:
                values.append(event.value)
                qualities.add(event.quality)
                if event.quality == "VALID" and abs(event.value - 0.5) < STATIC_LINEAR:
                    break
        self.assertIn("CHANGING", qualities)
        self.assertAlmostEqual(values[-1], 0.5, delta=STATIC_LINEAR)
        # A straight-line move in z: the readback only goes up.
        for earlier, later in zip(values, values[1:]):
            self.assertGreaterEqual(later, earlier - STATIC_LINEAR)
        self.client.wait_until_idle(WAIT)

    def test_a_request_without_a_reply_times_out(self):
        silent = socket.socket()
        silent.bind(("127.0.0.1", 0))
        silent.listen(1)
        self.addCleanup(silent.close)
        client = Client("127.0.0.1", silent.getsockname()[1], timeout=0.2)
        self.addCleanup(client.close)
        started = time.monotonic()
        with self.assertRaises(HexapodTimeout) as timeout:
            client.read("z")
        self.assertEqual(timeout.exception.reason, "TIMEOUT")
        self.assertIsInstance(timeout.exception, TimeoutError)
        self.assertLess(time.monotonic() - started, WAIT)

    def test_a_closed_port_is_a_connection_error(self):
        closed = socket.socket()
        closed.bind(("127.0.0.1", 0))
        port = closed.getsockname()[1]
        closed.close()
        with self.assertRaises(HexapodConnectionError) as refused:
            Client("127.0.0.1", port, timeout=2)
        self.assertEqual(refused.exception.reason, "CONNECTION")
        self.assertIsInstance(refused.exception, ConnectionError)

    def test_the_end_of_the_connection_fails_pending_subscriptions(self):
        client = Client("127.0.0.1", PORT, timeout=5)
        sub = client.subscribe("z", "periodic", period=1.0)
        sub.get(timeout=WAIT)
        client.request("quit")
        with self.assertRaises(HexapodConnectionError):
            while True:
                sub.get(timeout=WAIT)
        with self.assertRaises(HexapodConnectionError):
            client.read("z")
        client.close()

    def test_after_close_errors_say_this_client_closed_the_connection(self):
        client = Client("127.0.0.1", PORT, timeout=5)
        client.read("z")
        client.close()
        self.assertFalse(client.connected)
        for call in (lambda: client.read("z"), client.state, lambda: client.move_to(z=0.1)):
            with self.assertRaises(HexapodConnectionError) as closed:
                call()
            self.assertEqual(closed.exception.reason, "CONNECTION")
            self.assertIn("was closed by this client (close()); create a new Client", closed.exception.desc)
            self.assertNotIn("daemon", closed.exception.desc)
        client.close()  # again: nothing to do, no error

    def test_close_fails_a_waiting_request_with_the_same_reason(self):
        silent = socket.socket()  # accepts, never answers: the request waits until close()
        silent.bind(("127.0.0.1", 0))
        silent.listen(1)
        self.addCleanup(silent.close)
        client = Client("127.0.0.1", silent.getsockname()[1], timeout=WAIT)
        failure = {}

        def read():
            try:
                client.read("z")
            except HexapodError as e:
                failure["error"] = e

        reader = threading.Thread(target=read)
        reader.start()
        time.sleep(0.2)
        client.close()
        reader.join(timeout=WAIT)
        self.assertFalse(reader.is_alive())
        self.assertIsInstance(failure.get("error"), HexapodConnectionError)
        self.assertIn("was closed by this client (close())", failure["error"].desc)


class DeviceTest(unittest.TestCase):
    """The ophyd-like device."""

    def setUp(self):
        self.client = Client("127.0.0.1", PORT, timeout=10)
        self.addCleanup(self.client.close)
        self.client.wait_until_idle(WAIT)
        self.hexapod = Hexapod(self.client, name="m3")

    def test_set_returns_a_status_that_completes_with_the_move(self):
        status = self.hexapod.set({"z": 0.15, "y": 0.05})
        self.assertIsInstance(status, MoveStatus)
        done = []
        status.add_callback(lambda s: done.append(s.success))
        status.wait(WAIT)
        self.assertTrue(status.done)
        self.assertTrue(status.success)
        self.assertIsNone(status.exception())
        self.assertTrue(status.result.startswith("move complete"), status.result)
        self.assertEqual(done, [True])
        position = self.hexapod.position
        self.assertAlmostEqual(position["z"], 0.15, delta=STATIC_LINEAR)
        self.assertAlmostEqual(position["y"], 0.05, delta=STATIC_LINEAR)
        # Six numbers set every axis.
        self.hexapod.set([0, 0, 0.1, 0, 0, 0]).wait(WAIT)
        self.assertAlmostEqual(self.hexapod.z.position, 0.1, delta=STATIC_LINEAR)
        self.assertAlmostEqual(self.hexapod.y.position, 0.0, delta=STATIC_LINEAR)

    def test_frames_limits_positions_and_reach(self):
        # The daemon is shared by the tests: every setting is put back.
        self.addCleanup(lambda: setattr(self.hexapod, "user_frame", [0] * 6))
        self.addCleanup(lambda: setattr(self.hexapod, "user_limits", {}))
        self.hexapod.user_frame = [0, 0, 0.5, 0, 0, 0]  # U 0.5 mm up: the platform at home reads z = -0.5
        self.assertAlmostEqual(self.hexapod.z.position, -0.5, delta=STATIC_LINEAR)
        self.hexapod.user_limits = {"z": [-1, 0]}
        with self.assertRaises(HexapodError) as refused:
            self.hexapod.set({"z": 0.2})
        self.assertEqual(refused.exception.reason, "OUT_OF_RANGE")
        self.assertIn("user limit", str(refused.exception))
        reach = self.hexapod.reach()
        self.assertEqual(reach["z"][1], 0)
        self.hexapod.save_position("py-test", {"z": -0.2})
        self.addCleanup(lambda: self.hexapod.delete_position("py-test"))
        self.hexapod.goto_position("py-test").wait(WAIT)
        self.assertAlmostEqual(self.hexapod.z.position, -0.2, delta=STATIC_LINEAR)
        self.assertIn("py-test", self.hexapod.positions)
        self.hexapod.set({"z": -0.5}).wait(WAIT)

    def test_an_axis_is_a_positioner(self):
        axis = self.hexapod.phi
        self.assertEqual(axis.name, "m3_phi")
        self.assertEqual(axis.egu, "deg")
        self.assertEqual(axis.limits, (-2.0, 2.0))
        axis.set(0.02).wait(WAIT)
        self.assertAlmostEqual(axis.position, 0.02, delta=STATIC_ANGULAR)
        self.assertEqual(axis.setpoint, 0.02)
        reading = axis.read()
        self.assertEqual(list(reading), ["m3_phi"])
        self.assertAlmostEqual(reading["m3_phi"]["value"], 0.02, delta=STATIC_ANGULAR)
        description = axis.describe()["m3_phi"]
        self.assertEqual(description["units"], "deg")
        self.assertEqual(description["dtype"], "number")
        self.assertEqual(description["shape"], [])
        self.assertTrue(description["source"].endswith("/phi"))
        axis.move(0.0, timeout=WAIT)

    def test_read_and_describe_agree(self):
        reading = self.hexapod.read()
        description = self.hexapod.describe()
        self.assertEqual(list(reading), [f"m3_{axis}" for axis in AXES])
        self.assertEqual(list(reading), list(description))
        for key, value in reading.items():
            self.assertIsInstance(value["value"], float)
            self.assertGreater(value["timestamp"], 1.7e9)
        self.assertEqual(description["m3_x"]["units"], "mm")
        self.assertEqual(description["m3_psi"]["units"], "deg")
        self.assertEqual(description["m3_z"]["lower_ctrl_limit"], -40.0)
        configuration = self.hexapod.read_configuration()
        self.assertEqual(list(configuration), list(self.hexapod.describe_configuration()))
        self.assertGreater(configuration["m3_velocity"]["value"], 0)
        self.assertEqual(self.hexapod.hints["fields"][2], "m3_z")
        self.assertTrue(self.hexapod.trigger().done)

    def test_stop_fails_the_active_status_and_leaves_the_platform_between(self):
        self.hexapod.set({"z": 0.0}).wait(WAIT)
        status = self.hexapod.z.set(3.0)
        deadline = time.monotonic() + WAIT
        while self.hexapod.z.position < 0.05 and time.monotonic() < deadline:
            time.sleep(0.005)
        self.hexapod.stop()
        with self.assertRaises(HexapodError) as stopped:
            status.wait(WAIT)
        self.assertEqual(stopped.exception.reason, "MOVE_FAILED")
        self.assertIn("stopped", stopped.exception.desc)
        self.assertFalse(status.success)
        self.assertEqual(self.client.wait_until_idle(WAIT), "ON")
        z = self.hexapod.z.position
        self.assertGreater(z, 0.05)
        self.assertLess(z, 3.0 - STATIC_LINEAR)

    def test_limits_and_describe_count_the_user_limits(self):
        self.addCleanup(lambda: setattr(self.hexapod, "user_limits", {}))
        self.hexapod.user_limits = {}
        self.assertEqual(self.hexapod.z.limits, (-40.0, 40.0))
        # Narrower than the machine's range on one side, wider on the other: the tighter of each wins.
        self.hexapod.user_limits = {"z": [-1, 2.5], "x": [-50, 3]}
        self.assertEqual(self.hexapod.z.limits, (-1, 2.5))
        self.assertEqual(self.hexapod.x.limits, (-10.0, 3))
        self.assertEqual(self.hexapod.y.limits, (-5.0, 5.0))
        description = self.hexapod.describe()
        self.assertEqual((description["m3_z"]["lower_ctrl_limit"], description["m3_z"]["upper_ctrl_limit"]), (-1, 2.5))
        self.assertEqual((description["m3_x"]["lower_ctrl_limit"], description["m3_x"]["upper_ctrl_limit"]), (-10.0, 3))
        axis = self.hexapod.z.describe()["m3_z"]
        self.assertEqual((axis["lower_ctrl_limit"], axis["upper_ctrl_limit"]), (-1, 2.5))
        # Another client's change is seen at the next call.
        self.client.write("user_limits", {})
        self.assertEqual(self.hexapod.z.limits, (-40.0, 40.0))

    def test_limits_follow_the_pose_and_are_the_reach(self):
        """An axis' limits and describe()'s ctrl limits are the device's present limits:
        how far the axis can go from the set point with the others where they are (Reach).
        With z at 38 mm the legs leave theta less room than at home (issue 26)."""
        self.hexapod.set([0, 0, 0, 0, 0, 0]).wait(WAIT)
        self.addCleanup(lambda: self.hexapod.set([0, 0, 0, 0, 0, 0]).wait(WAIT))
        at_home = self.hexapod.theta.limits
        for limit, reach in zip(at_home, self.hexapod.reach()["theta"]):
            self.assertAlmostEqual(limit, reach, delta=STATIC_ANGULAR)
        self.hexapod.z.set(38.0).wait(WAIT)
        up = self.hexapod.theta.limits
        reach = self.hexapod.reach()["theta"]
        self.assertLess(up[1], at_home[1] - 1e-3)  # the limits differ after the move...
        self.assertAlmostEqual(up[0], reach[0], delta=STATIC_ANGULAR)  # ...and are the reach
        self.assertAlmostEqual(up[1], reach[1], delta=STATIC_ANGULAR)
        for description in (self.hexapod.describe()["m3_theta"], self.hexapod.theta.describe()["m3_theta"]):
            self.assertEqual((description["lower_ctrl_limit"], description["upper_ctrl_limit"]), up)
        self.hexapod.z.set(0.0).wait(WAIT)
        for limit, home in zip(self.hexapod.theta.limits, at_home):
            self.assertAlmostEqual(limit, home, delta=STATIC_ANGULAR)

    def test_axes_set_one_after_the_other_both_arrive(self):
        """bluesky's mv(m3.x, 0.2, m3.y, -0.1): two sets in a row (they join one move, the
        device's merge window); both statuses succeed with both axes there."""
        self.hexapod.set([0, 0, 0, 0, 0, 0]).wait(WAIT)
        self.addCleanup(lambda: self.hexapod.set([0, 0, 0, 0, 0, 0]).wait(WAIT))
        counters = lambda: self.client.read_value("diagnostics")["supervisor"]
        before = counters()
        x_status = self.hexapod.x.set(0.2)
        y_status = self.hexapod.y.set(-0.1)  # before issue 26: HexapodError NOT_ALLOWED
        x_status.wait(WAIT)
        y_status.wait(WAIT)
        self.assertTrue(x_status.success and y_status.success)
        self.assertAlmostEqual(self.hexapod.x.position, 0.2, delta=STATIC_LINEAR)
        self.assertAlmostEqual(self.hexapod.y.position, -0.1, delta=STATIC_LINEAR)
        after = counters()
        # One move: the sets write the axes, and the second joins the first's window.
        self.assertEqual(after["moves"] - before["moves"], 1)
        self.assertEqual(after["retargets"], before["retargets"])
        # A set to where the axis is moves nothing and is done at once, successfully.
        again = self.hexapod.x.set(0.2)
        again.wait(WAIT)
        self.assertTrue(again.success)
        self.assertEqual(counters()["moves"], after["moves"])

    def test_an_axis_is_moving_only_while_it_changes(self):
        """moving (ophyd's): during a z move z is moving, x is not; all done at the end."""
        self.hexapod.set([0, 0, 0, 0, 0, 0]).wait(WAIT)
        self.addCleanup(lambda: self.hexapod.set([0, 0, 0, 0, 0, 0]).wait(WAIT))
        self.assertFalse(self.hexapod.moving)
        status = self.hexapod.z.set(3.0)
        seen = []
        deadline = time.monotonic() + WAIT
        while not status.done and time.monotonic() < deadline:
            seen.append((self.hexapod.x.moving, self.hexapod.z.moving))
            time.sleep(0.01)
        status.wait(WAIT)
        self.assertTrue(any(z for _, z in seen), seen)
        self.assertFalse(any(x for x, _ in seen), seen)
        self.assertFalse(self.hexapod.z.moving)
        self.assertFalse(self.hexapod.moving)

    def test_a_nan_move_names_the_axis_and_sends_nothing(self):
        z = self.hexapod.z.position
        for move in (lambda: self.client.move_to(z=float("nan")),
                     lambda: self.hexapod.z.set(float("nan")),
                     lambda: self.hexapod.set([0, 0, float("nan"), 0, 0, 0]),
                     lambda: self.hexapod.set({"x": 0.1, "z": float("inf")})):
            with self.assertRaises(HexapodError) as refused:
                move()
            self.assertEqual(refused.exception.reason, "INVALID_VALUE")
            # An axis' set() writes its attribute (the merge window), the others send MoveTo.
            self.assertRegex(refused.exception.desc, r"^(MoveTo: z = |write z: )(nan|inf) is not a finite number")
        with self.assertRaises(HexapodError) as refused:
            self.client.write("position", [0, 0, 0, 0, float("nan"), 0])
        self.assertIn("write position: phi = nan is not a finite number", refused.exception.desc)
        self.assertEqual(self.client.state(), "ON")
        self.assertEqual(self.hexapod.z.position, z)

    def test_a_refused_set_raises_at_once(self):
        with self.assertRaises(HexapodError) as refused:
            self.hexapod.x.set(50)
        self.assertEqual(refused.exception.reason, "OUT_OF_RANGE")
        with self.assertRaises(ValueError):
            self.hexapod.set([1, 2, 3])


class FlyScanTest(unittest.TestCase):
    """fly(), record() and recorded_data() (docs/fly-scans.md)."""

    def setUp(self):
        self.client = Client("127.0.0.1", PORT, timeout=10)
        self.addCleanup(self.client.close)
        self.client.wait_until_idle(WAIT)
        self.hexapod = Hexapod(self.client, name="m3", timeout=WAIT)

    def test_fly_returns_a_row_per_trigger_on_the_line(self):
        result = self.hexapod.fly({"z": [0.1, 0.6]}, 40, 0.05)
        self.assertIsInstance(result, FlyScanResult)
        self.assertEqual(result.state, "done")
        self.assertEqual(result.columns, ["time"] + list(AXES))
        self.assertEqual(len(result.rows), 41)
        for k, row in enumerate(result.rows):
            self.assertAlmostEqual(row["z"], 0.1 + 0.0125 * k, delta=STATIC_LINEAR)  # 1 um
            self.assertAlmostEqual(row["time"], 0.05 * k, delta=1e-3 * max(k, 1))
            if k:
                self.assertAlmostEqual(row["time"] - result.rows[k - 1]["time"], 0.05, delta=1e-3)
        # The recorder's rows of the line (one per estimate, on the drive clock), through the triggers' z.
        data = self.hexapod.recorded_data(result.recorded["from"], result.recorded["to"])
        self.assertEqual(data.columns[:3], ["time", "plan_time", "x"])
        self.assertEqual(data.units[data.columns.index("z")], "mm")
        self.assertGreater(len(data.rows), 41)
        times = data.column("time")
        self.assertEqual(times, sorted(times))
        self.assertGreaterEqual(times[0], result.recorded["from"])
        self.assertLessEqual(times[-1], result.recorded["to"])
        z = data.column("z")
        self.assertLess(z[0], 0.1)
        self.assertGreater(z[-1], 0.6)
        sparse = self.hexapod.recorded_data(result.recorded["from"], result.recorded["to"], every=10)
        self.assertAlmostEqual(len(sparse.rows), len(data.rows) / 10, delta=1)
        self.assertEqual(self.hexapod.fly_result().rows, result.rows)

    def test_a_refused_fly_scan_raises_before_moving(self):
        before = self.client.position()
        with self.assertRaises(HexapodError) as refused:
            self.hexapod.fly({"z": [38, 42]}, 4, 2.0)  # beyond z's 40 mm
        self.assertEqual(refused.exception.reason, "OUT_OF_RANGE")
        with self.assertRaises(HexapodError) as unknown:
            self.hexapod.fly({"q": [0, 1]}, 4, 0.05)
        self.assertEqual(unknown.exception.reason, "UNKNOWN_ATTRIBUTE")
        self.assertEqual(self.client.state(), "ON")
        self.assertAlmostEqual(self.client.position()["z"], before["z"], delta=STATIC_LINEAR)

    def test_a_stopped_fly_scan_raises_with_the_triggers_fired(self):
        other = Client("127.0.0.1", PORT, timeout=10)
        self.addCleanup(other.close)

        def stop_during_the_line():
            deadline = time.monotonic() + WAIT
            while "trigger 1" not in other.status() and time.monotonic() < deadline:
                time.sleep(0.002)
            other.stop()

        stopper = threading.Thread(target=stop_during_the_line)
        stopper.start()
        with self.assertRaises(FlyScanError) as stopped:
            self.hexapod.fly({"z": [0.0, 1.0]}, 200, 0.05)  # 10 s of scanning on the drive's clock
        stopper.join(WAIT)
        result = stopped.exception.result
        self.assertEqual(stopped.exception.reason, "MOVE_FAILED")
        self.assertEqual(result.state, "stopped")
        self.assertGreaterEqual(len(result.rows), 1)
        self.assertLess(len(result.rows), 201)
        for k, row in enumerate(result.rows):
            if row["z"] is None:  # a trigger at the stop whose pose the recorder lacks: the message says so
                self.assertIn("not in the recorder", result.message)
                continue
            self.assertAlmostEqual(row["z"], 0.005 * k, delta=STATIC_LINEAR)

    def test_record_starts_and_stops_the_recorder(self):
        status = self.hexapod.record(on=True, clear=True)
        self.assertTrue(status["on"])
        deadline = time.monotonic() + WAIT
        while self.hexapod.record()["rows"] < 50 and time.monotonic() < deadline:
            time.sleep(0.01)
        status = self.hexapod.record(on=False)
        self.assertFalse(status["on"])
        data = self.hexapod.recorded_data()
        self.assertEqual(len(data.rows), status["rows"])
        self.assertGreaterEqual(len(data.rows), 50)
        times = data.column("time")
        self.assertEqual(times, sorted(times))
        self.assertAlmostEqual(data.column("z")[-1], self.client.position()["z"], delta=STATIC_LINEAR)


if __name__ == "__main__":
    unittest.main()
