#!/usr/bin/python3
"""Tango against the JSON port, one daemon, one run (docs/performance.md, "Tango"):
  - round trip of PyTango's read_attribute('z') against a JSON {"op":"read","attrs":["z"]}
    line on a socket, both from this Python process, interleaved in blocks;
  - change events of z during a move: how many per second (against the estimate rate)
    and their latency from the encoder sample (the event's own time) to the PyTango
    callback (same host, same clock).
Run: /usr/bin/python3 bench/tango_bench.py [--hexapodd build/server/hexapodd] [--reads 3000]
"""
import argparse
import json
import os
import pathlib
import re
import socket
import statistics
import subprocess
import tempfile
import threading
import time

import tango

ROOT = pathlib.Path(__file__).resolve().parents[1]


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def pct(values, p):
    values = sorted(values)
    return values[min(len(values) - 1, int(p / 100 * len(values)))]


def summary(name, seconds):
    us = [s * 1e6 for s in seconds]
    return (f"| {name} | {len(us)} | {statistics.median(us):.0f} us | {statistics.mean(us):.0f} us | "
            f"{pct(us, 99):.0f} us |")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--hexapodd", default=str(ROOT / "build" / "server" / "hexapodd"))
    ap.add_argument("--config", default=str(ROOT / "config" / "hexapodd.json"))
    ap.add_argument("--reads", type=int, default=3000)
    args = ap.parse_args()

    with tempfile.TemporaryDirectory(prefix="tango-bench-") as tmp:
        env = dict(os.environ, ORBunixTransportDirectory=tmp)
        tango_port = free_port()
        proc = subprocess.Popen([args.hexapodd, "--config", args.config, "--port", "0", "--state-dir", tmp,
                                 "--tango-port", str(tango_port), "--log-level", "warn"],
                                stdout=subprocess.PIPE, text=True, env=env)
        try:
            json_port = None
            while json_port is None:
                line = proc.stdout.readline()
                if not line:
                    raise SystemExit("hexapodd ended before listening")
                m = re.match(r"hexapodd listening on [\d.]+:(\d+)", line)
                if m:
                    json_port = int(m.group(1))
            proxy = tango.DeviceProxy(f"tango://127.0.0.1:{tango_port}/sim/hexapod/m3#dbase=no")
            sock = socket.create_connection(("127.0.0.1", json_port))
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            reader = sock.makefile("rb")

            def json_read(i):
                sock.sendall(b'{"id":%d,"op":"read","attrs":["z"]}\n' % i)
                reply = json.loads(reader.readline())
                assert reply["ok"], reply

            for i in range(200):  # warm both paths
                proxy.read_attribute("z")
                json_read(i)
            tango_times, json_times = [], []
            block = 100
            for start in range(0, args.reads, block):
                for _ in range(block):
                    t0 = time.perf_counter()
                    proxy.read_attribute("z")
                    tango_times.append(time.perf_counter() - t0)
                for i in range(block):
                    t0 = time.perf_counter()
                    json_read(start + i)
                    json_times.append(time.perf_counter() - t0)

            events = []
            lock = threading.Lock()

            def on_z(event):
                now = time.time()
                if not event.err:
                    with lock:
                        events.append((now, event.attr_value.time.totime(), event.attr_value.quality))

            sub = proxy.subscribe_event("z", tango.EventType.CHANGE_EVENT, on_z)
            time.sleep(0.3)
            with lock:
                events.clear()
            rate_hz = proxy.read_attribute("estimate_rate").value
            proxy.write_attribute("z", 1.0)
            t_move = time.monotonic()
            while proxy.state() == tango.DevState.MOVING and time.monotonic() - t_move < 30:
                time.sleep(0.01)
            move_s = time.monotonic() - t_move
            time.sleep(0.3)
            proxy.unsubscribe_event(sub)
            with lock:
                moving = [e for e in events if e[2] == tango.AttrQuality.ATTR_CHANGING]
            latencies = [(recv - sample) for recv, sample, _ in moving]
            span = (moving[-1][1] - moving[0][1]) if len(moving) > 1 else 0
            proxy.write_attribute("z", 0.0)

            print("| path | reads | median | mean | 99th percentile |")
            print("|---|---|---|---|---|")
            print(summary("PyTango `read_attribute('z')`", tango_times))
            print(summary("JSON `read z` (Python socket)", json_times))
            print()
            print(f"Tango/JSON ratio: median {statistics.median(tango_times) / statistics.median(json_times):.2f}, "
                  f"mean {statistics.mean(tango_times) / statistics.mean(json_times):.2f}")
            print()
            lat = [x * 1e6 for x in latencies]
            if lat:
                print(f"change events of z during a 1 mm move ({move_s:.2f} s, estimate rate {rate_hz:.0f} Hz): "
                      f"{len(moving)} CHANGING events over {span:.2f} s of samples = "
                      f"{len(moving) / span if span else 0:.0f} events/s; latency encoder sample -> PyTango callback: "
                      f"median {statistics.median(lat):.0f} us, 99th percentile {pct(lat, 99):.0f} us, "
                      f"max {max(lat):.0f} us")
            else:
                print("no change events received during the move")
        finally:
            proc.terminate()
            proc.wait(timeout=20)


if __name__ == "__main__":
    main()
