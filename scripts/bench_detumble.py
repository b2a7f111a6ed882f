"""The minimum-time detumbling search as users call it (`Scenario.detumble("optimal", ...)`, what
`vmscap detumble --law optimal` runs): the 7-DoF space robot rigidised within +-5 N m (free-floating),
the same under a 3 N m bound on the grasp moment (joints +-50 N m), the same brought to rest with reaction
wheels (2 N m, joints +-5 N m; `space_robot_wheels.toml`), and Vyas et al.'s planar chaser
(2022: 100 kg, links 10 / 8 / 4 kg, a 50 kg, 3 kg m^2 target at 5 deg/s; joints 0.5 N m, base 2.5 N m
and 2 N; `models/scenarios/vyas_detumble.toml`) brought to rest; beside each, the `qp` law on the same
case as the baseline that needs no optimal-control solver.

    python scripts/bench_detumble.py [--repeat 3] [--only NAME]

Each row: the median wall time of the whole call (the horizon search, solves and the re-simulation) and
its process CPU time (what the call itself used: on a machine shared with other jobs the wall time
grows with their load, the CPU time much less), the time to rest against the joint-momentum estimate
and the closed-form bound where one exists, and the plan-re-simulation gap. With --repeat 1 the first
optimal row also pays crocoddyl's import (~0.4 s, Pinocchio's meshcat visualizer with it).
"""

from __future__ import annotations

import argparse
import statistics
import time

import vmscap

CASES = (("space robot +-5 N m", "space_robot_capture.toml", dict(joint_torque_limit=5.0)),
         ("space robot grasp 3 N m", "space_robot_capture.toml", dict(joint_torque_limit=50.0, grasp_moment_limit=3.0)),
         ("Vyas planar, to rest", "vyas_detumble.toml", {}),
         # seeded by the qp law's run (`optimal_law.qp_seed`): minutes, not seconds (--only wheels)
         ("space robot wheels, rest", "space_robot_wheels.toml", dict(joint_torque_limit=5.0)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--only", default="", help="run the cases whose name holds this text")
    args = parser.parse_args()
    print(f"{'case':<26} {'law':<8} {'wall s':>8} {'cpu s':>8} {'T s':>8} {'estimate s':>11} {'bound s':>8} {'gap':>9}")
    for name, file, options in (c for c in CASES if args.only in c[0]):
        sc = vmscap.Scenario.load(vmscap.models_dir() / "scenarios" / file)
        for law in ("optimal", "qp"):
            walls, cpus, result = [], [], None
            for _ in range(args.repeat):
                started, cpu = time.perf_counter(), time.process_time()
                result = sc.detumble(law, **options)
                walls.append(time.perf_counter() - started)
                cpus.append(time.process_time() - cpu)
            assert result is not None
            d = result.to_dict()
            fmt = lambda x, f: format(x, f) if x is not None else "-"  # noqa: E731
            print(f"{name:<26} {law:<8} {statistics.median(walls):8.2f} {statistics.median(cpus):8.2f} "
                  f"{fmt(d['time_to_rest'], '8.3f'):>8} "
                  f"{fmt(d['estimate'], '11.3f'):>11} {fmt(d['bound'], '8.3f'):>8} {fmt(d['resimulation_gap'], '9.1e'):>9}")


if __name__ == "__main__":
    main()
