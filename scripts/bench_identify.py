"""Median wall time per mass estimate for every identification method, on this machine.

    python scripts/bench_identify.py [--repeat 5] [--capture pinv|weld]

The data are the thesis's Simulation 1 (theta0, q1, q2 actuated, guessed mass 2000 kg), simulated
once; each method then estimates the mass `repeat` times. The thesis's discrete fit took 30 ms
in Maple/Wolfram on a laptop; the goal for `nonlinear` is 30 ms.
"""

import argparse
import platform
import statistics
import time

import vmscap
from vmscap.identify import METHODS, identify, simulate_measurements

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--repeat", type=int, default=5)
parser.add_argument("--capture", default="pinv", choices=("pinv", "weld", "hinge"))
args = parser.parse_args()

sc = vmscap.Scenario.load(vmscap.models_dir() / "scenarios" / "thesis_sim1_control.toml").with_simulation(capture=args.capture)
meas = simulate_measurements(sc, 2000.0)
print(f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, {args.capture} capture, "
      f"{len(meas.t)} samples x {len(meas.names)} joints, {args.repeat} runs each")
print(f"{'method':20s} {'median':>10s} {'min':>10s} {'max':>10s}   mass")
for method in METHODS:
    times, mass = [], None
    for _ in range(args.repeat):
        start = time.perf_counter()
        mass = identify(sc, meas, 2000.0, method).mass
        times.append(time.perf_counter() - start)
    print(f"{method:20s} {1e3 * statistics.median(times):8.1f} ms {1e3 * min(times):8.1f} ms "
          f"{1e3 * max(times):8.1f} ms   {mass:.2f} kg")
