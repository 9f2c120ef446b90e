#!/usr/bin/env python3
"""Run a command on a busy machine: N CPU-bound processes (default: one per core) beside it.

    python3 bench/busy.py [--hogs N] -- ./dev demo --out /tmp/busy_demo
    python3 bench/busy.py -- ./dev test

Each hog is ``python -c 'while True: pass'``, started before the command and ended by its own pid
when the command ends (or this script is interrupted). Prints the command's wall time on stderr
and exits with its exit status. Needs nothing but the standard library.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hogs", type=int, default=os.cpu_count() or 2, help="busy processes (default: the cores)")
    parser.add_argument("command", nargs=argparse.REMAINDER, help="the command, after --")
    args = parser.parse_args()
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not command:
        parser.error("give the command to run after --")
    if args.hogs < 0:
        parser.error(f"--hogs must be >= 0, got {args.hogs}")
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.hogs)]
    t0 = time.monotonic()
    try:
        code = subprocess.call(command)
    except KeyboardInterrupt:
        code = 130
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    print(f"busy.py: {' '.join(command)} exited {code} after {time.monotonic() - t0:.0f} s beside "
          f"{args.hogs} busy process(es)", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
