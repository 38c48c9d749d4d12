#!/usr/bin/python3
"""Compile each translation unit of a build's compile_commands.json again, two at a time,
with the object sent to /tmp, and print the CPU time (user + system of the compiler) and
the wall time of the slowest: where a clean build's time goes (docs/performance.md,
"Build time"). The CPU time hardly depends on what else the machine runs; the wall time
does. Run it after a build: a precompiled header the commands use must exist.

    /usr/bin/python3 scripts/tu-times.py build/compile_commands.json [--jobs 2] [--top 15] [--match REGEX]
"""
import argparse
import concurrent.futures
import json
import os
import re
import subprocess
import tempfile
import time


def compile_once(entry, scratch):
    out = os.path.join(scratch, f"{abs(hash(entry['file']))}.o")
    command = re.sub(r"-o \S+", "-o " + out, entry["command"])
    start = time.monotonic()
    child = subprocess.Popen("exec " + command, shell=True, cwd=entry["directory"], stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(child.pid, 0)
    seconds = time.monotonic() - start
    child.returncode = os.waitstatus_to_exitcode(status)
    if os.path.exists(out):
        os.remove(out)
    return usage.ru_utime + usage.ru_stime, seconds, child.returncode, os.path.relpath(entry["file"], entry["directory"])


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("database")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--top", type=int, default=15)
    parser.add_argument("--match", help="only the units whose file matches this regular expression")
    args = parser.parse_args()
    with open(args.database) as f:
        entries = json.load(f)
    if args.match:
        entries = [e for e in entries if re.search(args.match, e["file"])]
    with tempfile.TemporaryDirectory(prefix="tu-times-") as scratch:
        with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
            results = sorted(pool.map(lambda e: compile_once(e, scratch), entries), reverse=True)
    failed = [name for _, _, rc, name in results if rc != 0]
    print(f"{len(results)} translation units, {sum(r[0] for r in results):.0f} CPU s of compile in all"
          f" ({sum(r[1] for r in results):.0f} s wall, {os.getloadavg()[0]:.1f} load average at the end)"
          + (f"; {len(failed)} failed to compile: {', '.join(failed)}" if failed else ""))
    for cpu, wall, _, name in results[:args.top]:
        print(f"{cpu:6.1f} CPU s {wall:6.1f} s wall  {name}")


if __name__ == "__main__":
    main()
