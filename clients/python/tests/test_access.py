"""hexapod_client against a hexapodd with access control (docs/security.md).

Loopback clients are observers; tokens made by the real hexapod-token
(HEXAPOD_TOKEN_TOOL, which CTest sets) give operator. Checks: no token reads but
cannot move; a token (argument or HEXAPOD_TOKEN) logs in on connect; a wrong one
raises PERMISSION_DENIED without showing it; lock, unlock and ``locked()`` keep
another client's moves out (LOCKED, naming the holder) but not its Stop; a lock
ends with its connection; the ophyd-like device passes them through.
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest
from unittest import mock

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from hexapod_client import Client, Hexapod, HexapodError  # noqa: E402
from test_client import SOURCE, STATIC_LINEAR, WAIT, start_daemon, stop_daemon  # noqa: E402

WRONG_TOKEN = "0123456789abcdef" * 4


def make_token(tool, tokens, name, role):
    """hexapod-token add: the token it prints once."""
    done = subprocess.run([tool, "add", "--file", tokens, "--name", name, "--role", role],
                          capture_output=True, text=True, timeout=30, check=True)
    return done.stdout.split()[0]


def guarded_config(state_dir, rules):
    """A daemon configuration whose access list is `rules`, with the tokens file beside it."""
    hexapod = os.environ.get("HEXAPOD_M3_CONFIG", os.path.join(SOURCE, "config", "m3.json"))
    config = os.path.join(state_dir, "hexapodd.json")
    with open(config, "w") as f:
        json.dump({"server": {"bind": "127.0.0.1", "access": {"rules": rules, "tokens_file": "tokens"}},
                   "devices": [{"name": "sim/hexapod/m3", "hexapod": hexapod,
                                "drive": {"type": "sim", "start_homed": True}}]}, f)
    return config


def setUpModule():
    global DAEMON, PORT, STATE_DIR, ALICE, ROBOT, TOOL
    TOOL = os.environ.get("HEXAPOD_TOKEN_TOOL", os.path.join(SOURCE, "build", "tools", "hexapod-token"))
    if not os.access(TOOL, os.X_OK):
        raise unittest.SkipTest(f"no hexapod-token at {TOOL} (set HEXAPOD_TOKEN_TOOL)")
    STATE_DIR = tempfile.mkdtemp(prefix="hexapod_client_access_")
    tokens = os.path.join(STATE_DIR, "tokens")
    ALICE = make_token(TOOL, tokens, "alice", "operator")
    ROBOT = make_token(TOOL, tokens, "scan-robot", "operator")
    config = guarded_config(STATE_DIR, [{"network": "127.0.0.1", "role": "observer"}])
    DAEMON, PORT = start_daemon(STATE_DIR, config)


def tearDownModule():
    stop_daemon(DAEMON)
    shutil.rmtree(STATE_DIR, ignore_errors=True)


class AccessTest(unittest.TestCase):
    def client(self, **kwargs):
        client = Client("127.0.0.1", PORT, timeout=10, **kwargs)
        self.addCleanup(client.close)
        return client

    def setUp(self):
        self.alice = self.client(token=ALICE)
        self.alice.wait_until_idle(WAIT)

    def test_without_a_token_the_client_only_observes(self):
        observer = self.client()
        self.assertIsNone(observer.user)
        self.assertIsInstance(observer.read_value("z"), float)
        self.assertTrue(observer.check_move(z=0.1)["reachable"])
        with self.assertRaises(HexapodError) as refused:
            observer.move_to(z=0.3)
        self.assertEqual(refused.exception.reason, "PERMISSION_DENIED")
        self.assertIn("operator role", refused.exception.desc)
        with self.assertRaises(HexapodError) as no_lock:
            observer.lock()
        self.assertEqual(no_lock.exception.reason, "PERMISSION_DENIED")
        self.assertEqual(observer.state(), "ON")

    def test_a_token_logs_in_on_connect_and_moves(self):
        self.assertEqual((self.alice.user, self.alice.role), ("alice", "operator"))
        self.assertNotIn(ALICE, repr(self.alice))
        self.alice.move_to(z=0.2, wait=True, timeout=WAIT)
        self.assertAlmostEqual(self.alice.read_value("z"), 0.2, delta=STATIC_LINEAR)
        self.alice.move_to(z=0.0, wait=True, timeout=WAIT)
        # Reconnecting logs in again.
        self.alice.connect()
        self.assertEqual(self.alice.user, "alice")
        self.alice.stop()

    def test_the_token_may_come_from_the_environment(self):
        with mock.patch.dict(os.environ, {"HEXAPOD_TOKEN": ROBOT}):
            robot = self.client(device="sim/hexapod/m3")
        self.assertEqual(robot.user, "scan-robot")
        robot.stop()  # an operator's command
        self.assertEqual(robot.lock(), "sim/hexapod/m3")  # the client's device
        self.assertEqual(robot.unlock(), "sim/hexapod/m3")

    def test_a_wrong_token_raises_at_connect_without_showing_it(self):
        for source, kwargs, env in (("token=", {"token": WRONG_TOKEN}, {}),
                                    ("HEXAPOD_TOKEN", {}, {"HEXAPOD_TOKEN": WRONG_TOKEN})):
            with self.subTest(source=source), mock.patch.dict(os.environ, env):
                with self.assertRaises(HexapodError) as refused:
                    Client("127.0.0.1", PORT, timeout=10, **kwargs)
                self.assertEqual(refused.exception.reason, "PERMISSION_DENIED")
                self.assertIn(f"refused the token of {source}", refused.exception.desc)
                self.assertIn("unknown token", refused.exception.desc)
                self.assertNotIn(WRONG_TOKEN, str(refused.exception))

    def test_a_lock_keeps_other_clients_moves_out_but_not_their_stop(self):
        robot = self.client(token=ROBOT)
        self.assertEqual(self.alice.lock(), "sim/hexapod/m3")
        self.assertIn("alice", self.alice.request("state")["locked_by"])
        with self.assertRaises(HexapodError) as locked:
            robot.move_to(z=0.1)
        self.assertEqual(locked.exception.reason, "LOCKED")
        self.assertIn("locked by alice (operator)", locked.exception.desc)
        with self.assertRaises(HexapodError) as not_theirs:
            robot.unlock()
        self.assertEqual(not_theirs.exception.reason, "LOCKED")
        self.alice.move_to(z=3.0)
        robot.stop()  # any operator may stop a locked device
        self.assertEqual(robot.wait_until_idle(WAIT), "ON")
        self.assertLess(robot.read_value("z"), 3.0 - STATIC_LINEAR)
        self.assertEqual(self.alice.unlock(), "sim/hexapod/m3")
        self.assertNotIn("locked_by", robot.request("state"))
        robot.move_to(z=0.0, wait=True, timeout=WAIT)

    def test_locked_holds_the_lock_for_a_block_however_it_ends(self):
        robot = self.client(token=ROBOT)
        with self.alice.locked() as device:
            self.assertEqual(device, "sim/hexapod/m3")
            with self.assertRaises(HexapodError) as locked:
                robot.write("z", 0.1)
            self.assertEqual(locked.exception.reason, "LOCKED")
        self.assertNotIn("locked_by", robot.request("state"))
        with self.assertRaises(RuntimeError):
            with self.alice.locked():
                raise RuntimeError("a plan failed")
        self.assertNotIn("locked_by", robot.request("state"))
        # Another's lock: locked() raises LOCKED and holds nothing.
        with robot.locked():
            with self.assertRaises(HexapodError) as taken:
                with self.alice.locked():
                    self.fail("entered a block under another client's lock")
            self.assertEqual(taken.exception.reason, "LOCKED")
            self.assertIn("scan-robot", taken.exception.desc)

    def test_a_lock_ends_with_its_connection(self):
        holder = Client("127.0.0.1", PORT, timeout=10, token=ROBOT)
        holder.lock()
        self.assertIn("scan-robot", self.alice.request("state")["locked_by"])
        holder.close()
        for _ in range(500):  # the daemon notices the closed connection at once; bounded anyway
            if "locked_by" not in self.alice.request("state"):
                break
        self.assertNotIn("locked_by", self.alice.request("state"))
        self.alice.move_to(z=0.0, wait=True, timeout=WAIT)

    def test_the_device_passes_locks_through(self):
        hexapod = Hexapod(host="127.0.0.1", port=PORT, name="m3", token=ROBOT)
        self.addCleanup(hexapod.destroy)
        self.assertEqual(hexapod.client.user, "scan-robot")
        with hexapod.locked():
            with self.assertRaises(HexapodError) as locked:
                self.alice.move_to(z=0.1)
            self.assertEqual(locked.exception.reason, "LOCKED")
            hexapod.z.set(0.15).wait(WAIT)
        self.assertAlmostEqual(hexapod.z.position, 0.15, delta=STATIC_LINEAR)
        hexapod.lock()
        with self.assertRaises(HexapodError):
            self.alice.move_to(z=0.0)
        hexapod.unlock()
        self.alice.move_to(z=0.0, wait=True, timeout=WAIT)

    def test_the_daemon_log_holds_no_token(self):
        with open(os.path.join(STATE_DIR, "hexapodd.log"), errors="replace") as f:
            log = f.read()
        for token in (ALICE, ROBOT, WRONG_TOKEN):
            self.assertNotIn(token, log)


class TurnedAwayTest(unittest.TestCase):
    """An address the access list does not name: the daemon's reason, not a bare disconnect."""

    def test_the_refusal_carries_the_daemons_reason(self):
        state_dir = tempfile.mkdtemp(prefix="hexapod_client_turned_away_")
        self.addCleanup(shutil.rmtree, state_dir, True)
        make_token(TOOL, os.path.join(state_dir, "tokens"), "alice", "operator")
        daemon, port = start_daemon(state_dir, guarded_config(state_dir, [{"network": "10.0.0.0/8", "role": "operator"}]))
        self.addCleanup(stop_daemon, daemon)
        client = Client("127.0.0.1", port, timeout=10)
        self.addCleanup(client.close)
        with self.assertRaises(HexapodError) as refused:
            client.read("z")
        self.assertEqual(refused.exception.reason, "PERMISSION_DENIED")
        self.assertIn("127.0.0.1", refused.exception.desc)


if __name__ == "__main__":
    unittest.main()
