"""ws://HOST:P/ws carries the daemon's JSON protocol unchanged, one message a frame
(docs/panel.md): read, command, subscribe and its events, and the errors, as on the TCP
port. Run with /usr/bin/python3 (Debian's python3-websocket)."""
import json
import time

import pytest
import websocket

from conftest import DEVICE


@pytest.fixture
def ws(daemon):
    w = websocket.create_connection("ws://127.0.0.1:%d/ws" % daemon.http_port, timeout=10,
                                    origin="http://127.0.0.1:%d" % daemon.http_port)
    yield w
    w.close()


def ask(ws, request):
    ws.send(json.dumps(request))
    while True:
        message = json.loads(ws.recv())
        if "event" not in message:
            return message


def test_read_is_the_tcp_ports_reply(ws, client):
    reply = ask(ws, {"id": 1, "op": "read", "device": DEVICE, "attrs": ["z", "State"]})
    assert reply["id"] == 1 and reply["ok"] is True
    assert set(reply["values"]) == {"z", "State"}
    assert reply["values"]["State"]["value"] == client.state()
    assert list(reply["values"]["z"]) == ["value", "w_value", "quality", "time"]  # the documented key order


def test_a_command_and_its_refusal(ws):
    checked = ask(ws, {"id": 2, "op": "command", "name": "CheckMove", "arg": {"z": 100}})
    assert checked["ok"] and checked["result"]["reachable"] is False
    assert "z = 100 mm is above the maximum 40 mm" in checked["result"]["reasons"]
    refused = ask(ws, {"id": 3, "op": "command", "name": "MoveTo", "arg": {"z": 100}})
    assert refused["ok"] is False and refused["error"]["reason"] == "OUT_OF_RANGE"


def test_subscribe_sends_events_each_in_a_frame_of_its_own(ws, client):
    reply = ask(ws, {"id": 4, "op": "subscribe", "attrs": ["z", "State"], "min_interval": 0.05})
    assert reply["ok"], reply
    first = [json.loads(ws.recv()) for _ in range(2)]  # the current values come first
    assert {e["attr"] for e in first} == {"z", "State"}
    assert all(e["event"] == "change" and e["sub"] == reply["sub"] for e in first)
    z0 = next(e["value"] for e in first if e["attr"] == "z")
    assert client.command("MoveRelative", {"z": 0.2})["ok"]
    seen, states = [], []
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and not ("MOVING" in states and states[-1] == "ON" and seen and abs(seen[-1] - z0 - 0.2) < 0.002):
        e = json.loads(ws.recv())
        (seen if e["attr"] == "z" else states).append(e["value"])
    assert "MOVING" in states and states[-1] == "ON", states
    assert seen[-1] == pytest.approx(z0 + 0.2, abs=0.002), seen
    # Throttled: min_interval 0.05 s holds a move of about half a second to a dozen events or so.
    assert 2 <= len(seen) <= 40, seen
    assert ask(ws, {"id": 5, "op": "unsubscribe", "sub": reply["sub"]})["removed"] == 1


def test_errors_as_on_the_tcp_port(ws):
    bad = ask(ws, {"id": 6, "op": "fly"})
    assert bad["error"]["reason"] == "BAD_REQUEST" and "unknown op" in bad["error"]["desc"]
    ws.send('{"id":7,"op":"read",')
    broken = json.loads(ws.recv())
    assert broken["id"] is None and broken["error"]["reason"] == "BAD_REQUEST"
    unknown = ask(ws, {"id": 8, "op": "read", "attrs": ["nothing"]})
    assert unknown["error"]["reason"] == "UNKNOWN_ATTRIBUTE"
    ws.send(json.dumps({"id": 9, "op": "read", "attrs": ["x" * 20000]}))
    too_long = json.loads(ws.recv())
    assert too_long["error"]["reason"] == "LINE_TOO_LONG"
    assert ask(ws, {"id": 10, "op": "ping"})["pong"] is True  # and the connection goes on


def test_the_text_console_over_the_websocket(ws):
    ws.send("state")
    assert ws.recv().split()[0] in ("ON", "STANDBY", "MOVING")


def test_another_sites_page_may_not_open_it(daemon):
    with pytest.raises(websocket.WebSocketBadStatusException) as refused:
        websocket.create_connection("ws://127.0.0.1:%d/ws" % daemon.http_port, timeout=10,
                                    origin="http://attacker.example")
    assert refused.value.status_code == 403


def test_the_log_names_the_websockets_own_url(daemon):
    # The log's line says where a WebSocket client connects: ws://, not the page's http://.
    log = daemon.stderr_text()
    assert "(WebSocket ws://127.0.0.1:%d/ws)" % daemon.http_port in log, log
    assert "WebSocket http://" not in log
