"""The pose estimator as bench.py's row "plan: estimate 30 s of 10 Hz poses" calls it, with process
CPU time beside wall time (a loaded machine stretches wall time, not CPU time), against a baseline
checkout measured in the same run.

    python scripts/bench_estimate.py [--baseline DIR] [--window T] [--repeat 7] [--rounds 2]

DIR: a checkout of the code to compare with (e.g. `git worktree add DIR main`). Each tree runs in
its own process (its own imports), the trees alternating over `rounds`; every figure is the median
of `repeat` calls after one warm-up call.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def measure(window: float, repeat: int) -> dict:
    import vmscap
    from vmscap.plan import estimate, simulate_poses

    robot = vmscap.Scenario.load(vmscap.models_dir() / "scenarios" / "space_robot_capture.toml")
    poses = simulate_poses(robot, (0.0, window), rate=10.0, noise=(0.002, 0.001), seed=1)
    estimate(poses)
    walls, cpus = [], []
    for _ in range(repeat):
        wall, cpu = time.perf_counter(), time.process_time()
        estimate(poses)
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return {"wall": statistics.median(walls), "wall_min": min(walls), "cpu": statistics.median(cpus),
            "cpu_min": min(cpus)}


def run(tree: Path, window: float, repeat: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, __file__, "--child", "--window", str(window), "--repeat", str(repeat)],
                         env=env, cwd=tree, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path)
    parser.add_argument("--window", type=float, default=30.0)
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(measure(args.window, args.repeat)))
        return
    trees = [("this tree", ROOT)] + ([("baseline", args.baseline.resolve())] if args.baseline else [])
    for k in range(args.rounds):
        for name, tree in trees:
            r = run(tree, args.window, args.repeat)
            print(f"round {k + 1}, {name}: wall median {r['wall']:.3f} s (min {r['wall_min']:.3f}), "
                  f"CPU median {r['cpu']:.3f} s (min {r['cpu_min']:.3f})")


if __name__ == "__main__":
    main()
