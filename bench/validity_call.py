"""One validity call of the judge's cheap path: the compiled kernel against its numpy steps.

Not a test: run on demand, `./dev run python bench/validity_call.py [--states 1000] [--rounds 3]`.
States are test_fast_validity's four families (around rest, curled, anything, near rest);
each round times ``FastValidity.is_valid`` state by state with the kernel and with the numpy
steps (``compiled=False``) one after the other on the same states, then ``valid_many`` of all
of them both ways, and checks that every answer agrees.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from snake_head_planner.judge.fast_validity import FastValidity
from snake_head_planner.model.robot import load_robot

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "test"))
from test_fast_validity import _samples  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=1000)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    robot = load_robot()
    start = time.process_time()
    kernel = FastValidity(robot)
    print(f"first FastValidity (kernel compiled or loaded): {time.process_time() - start:.2f} s CPU; "
          f"kernel {'on' if kernel._kernel is not None else 'unavailable: both rows are the numpy steps'}")
    steps = FastValidity(robot, compiled=False)
    q = _samples(robot, np.random.default_rng(args.seed), args.states)
    print("| round | is_valid kernel µs | numpy µs | ratio | valid_many kernel µs/state | numpy µs/state | ratio |")
    print("|---|---|---|---|---|---|---|")
    for k in range(args.rounds):
        single = {}
        for name, check in (("kernel", kernel), ("steps", steps)):
            t0 = time.perf_counter()
            answers = [check.is_valid(row) for row in q]
            single[name] = ((time.perf_counter() - t0) / len(q) * 1e6, np.array(answers))
        batch = {}
        for name, check in (("kernel", kernel), ("steps", steps)):
            t0 = time.perf_counter()
            answers = check.valid_many(q)
            batch[name] = ((time.perf_counter() - t0) / len(q) * 1e6, answers)
        agree = all(np.array_equal(d["kernel"][1], d["steps"][1]) for d in (single, batch))
        if not agree:
            raise SystemExit("the kernel and the numpy steps disagree")
        print(f"| {k + 1} | {single['kernel'][0]:.2f} | {single['steps'][0]:.2f} | "
              f"{single['steps'][0] / single['kernel'][0]:.1f}x | {batch['kernel'][0]:.2f} | {batch['steps'][0]:.2f} | "
              f"{batch['steps'][0] / batch['kernel'][0]:.1f}x |")
    print(f"{len(q)} states, {single['kernel'][1].mean():.1%} valid; every answer the same both ways")


if __name__ == "__main__":
    main()
