"""What batching fits across cases buys: the closed loop with and without its sensitivities for K
cases in one integration, and a sweep's cases identified together against one by one.

    python scripts/bench_batch.py [--repeat 5]

Simulation 1, weld, the controller's guess 2000 kg, the fit's tolerances; the cases' masses and
velocities drawn like the shipped random sweep's. Medians of `repeat` runs, per case.
"""

from __future__ import annotations

import argparse

import numpy as np
from bench import timed

import vmscap
from vmscap import sweep
from vmscap.identify.data import controller_with_guess
from vmscap.identify.parameters import MassAndTwist
from vmscap.variational import ClosedLoopSensitivities


def median_time(fn, repeat: int) -> float:
    return timed(fn, repeat)["median"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    sc = vmscap.Scenario.load(vmscap.models_dir() / "scenarios" / "thesis_sim1_control.toml")
    param = MassAndTwist.of(sc)
    model = ClosedLoopSensitivities(sc, "weld", controller_with_guess(sc, 2000.0))
    times = np.linspace(0.0, 10.0, 1001)
    rng = np.random.default_rng(0)
    print(f"{'cases':>6s} {'motion (ms/case)':>18s} {'with sensitivities (ms/case)':>30s}")
    for k in (1, 8, 32):
        thetas = np.column_stack([rng.uniform(1500, 4500, k), rng.uniform(0.8, 1.2, k), np.zeros(k), np.full(k, 0.01)])
        cases = param.cases(sc, thetas, 2000.0)
        inertial = np.array([param.inertia_jacobian(sc, th) for th in thetas])
        scale = np.array([param.scale(sc, th) for th in thetas])
        cost = [median_time(lambda s=s: model.run(cases, times, rtol=1e-8, atol=1e-10, sensitivities=s,
                                                  inertial=inertial if s else None, scale=scale), args.repeat) / k
                for s in (False, True)]
        print(f"{k:6d} {1e3 * cost[0]:18.2f} {1e3 * cost[1]:30.2f}")
    spec = sweep.load_sweep(vmscap.models_dir() / "sweeps" / "random_captures.toml")
    items = [(i, spec.case(i)) for i in range(16) if i not in (7, 9)]  # 7, 9: seconds each, alone or not
    run = (str(spec.scenario), spec.method, spec.noise, spec.fit)
    alone = median_time(lambda: [sweep.run_case(run[0], i, c, *run[1:]) for i, c in items], 1) / len(items)
    together = median_time(lambda: list(sweep.run_cases_together(run[0], items, *run[1:])), 1) / len(items)
    print(f"random_captures cases 0-15 but 7, 9 (weld and hinge): one by one {1e3 * alone:.0f} ms per case, "
          f"together {1e3 * together:.0f} ms per case ({alone / together:.2f}x)")


if __name__ == "__main__":
    main()
