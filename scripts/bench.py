"""vmscap as users call it, against baselines measured in the same run: the commands as processes
(start-up included), impact maps, `Scenario.simulate()` with its Trajectory, 10 s of controlled
motion at equal accuracy, one mass estimate per method, the 3D estimate, a sweep's cases, a capture plan.

    python scripts/bench.py [--repeat 7] [--cases 40] [--out DIR]     (MuJoCo: pip install -e '.[bench]')

Every figure is the median of `repeat` runs (min and max beside it); "ratio" is the baseline's
median over vmscap's. Baselines (scripts/bench_baselines.py): "numpy", the thesis's approach by
hand (Appendix A's closed forms, solve_ivp, least_squares), and "mujoco", the same tree in MuJoCo.
The simulation row compares at equal accuracy: each integrator's tolerance is the loosest that
keeps the final state within ACCURACY of a reference at rtol 1e-13. --out writes bench.json and
bench.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import bench_baselines as base
import numpy as np

import vmscap
from vmscap.identify import METHODS, identify, simulate_measurements
from vmscap.identify.data import controller_with_guess

ACCURACY = 1e-8  # max |final state - reference| (rad, m, rad/s, m/s) of the 10 s simulation
TOLERANCES = [10.0 ** -k for k in range(5, 14)]
GUESS = 2000.0


def timed(fn, repeat: int) -> dict:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return {"median": statistics.median(times), "min": min(times), "max": max(times)}


def loosest(run, reference) -> tuple[float, float]:
    """The loosest tolerance whose final state is within ACCURACY of the reference, and its error."""
    for rtol in TOLERANCES:
        err = float(np.max(np.abs(run(rtol) - reference)))
        if err <= ACCURACY:
            return rtol, err
    raise RuntimeError("no tolerance reaches the accuracy")


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import pinocchio

    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, Pinocchio {pinocchio.__version__}, "
            f"numpy {np.__version__}" + (f", MuJoCo {_mujoco_version()}" if _mujoco_version() else ""))


def _mujoco_version():
    try:
        import mujoco
    except ImportError:
        return None
    return mujoco.__version__


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--cases", type=int, default=40, help="capture cases in the batch row")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    rows = []

    def row(task, engine, stats, **extra):
        rows.append({"task": task, "engine": engine, **stats, **extra})
        ratio = ""
        mine = [r for r in rows if r["task"] == task and r["engine"] == "vmscap"]
        if engine != "vmscap" and mine:
            ratio = f"{stats['median'] / mine[0]['median']:8.1f}x"
        note = extra.get("note", "")
        print(f"{task:34s} {engine:14s} {1e3 * stats['median']:10.3f} {1e3 * stats['min']:10.3f} "
              f"{1e3 * stats['max']:10.3f} ms {ratio:>9s}  {note}", flush=True)

    print(machine())
    print(f"{'task':34s} {'engine':14s} {'median':>10s} {'min':>10s} {'max':>10s}    {'ratio':>9s}")
    scenarios = vmscap.models_dir() / "scenarios"
    sc = vmscap.Scenario.load(scenarios / "thesis_sim1_control.toml")

    # the commands as a user runs them: a fresh process each, start-up included
    vmscap_cmd = [str(Path(sys.executable).parent / "vmscap")]
    floor = [sys.executable, "-c", "import numpy, pinocchio"]

    def process(argv):
        return lambda: subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    row("process: import numpy, pinocchio", "python", timed(process(floor), args.repeat),
        note="the floor: what any Pinocchio program pays")
    for name, argv in (("vmscap --help", ["--help"]), ("vmscap impact --json", ["impact", "--json"]),
                       ("vmscap simulate --json", ["simulate", str(scenarios / "thesis_sim1_control.toml"), "--json",
                                                   "--quiet"]),
                       ("vmscap identify --json", ["identify", "--guess-mass", "2000", "--json"])):
        row(f"process: {name}", "vmscap", timed(process(vmscap_cmd + argv), args.repeat))

    # Scenario.simulate(), the Trajectory included, as a user calls it: the scenario's own tolerance
    controlled = sc.with_control(guess_mass=GUESS)
    t = np.linspace(0.0, 10.0, 1001)
    rtol = sc.spec.simulation.rtol
    from scipy.integrate import solve_ivp

    for capture, rhs in (("weld", base.numpy_loop(sc, GUESS)), ("pinv", base.numpy_pinv_loop(sc, GUESS))):
        task = f"Scenario.simulate() 10 s ({capture})"
        traj = controlled.simulate(capture=capture)
        row(task, "vmscap", timed(lambda: controlled.simulate(capture=capture), args.repeat),
            note=f"controlled, rtol {rtol:g}, the Trajectory's states computed when asked")
        x0 = np.concatenate([sc.p0, base.numpy_impact(sc, capture)])

        def numpy_run():
            return solve_ivp(rhs, (0, 10), x0, method="DOP853", t_eval=t, rtol=rtol, atol=rtol * 1e-2).y

        diff = float(np.max(np.abs(numpy_run()[:5].T - traj.p)))
        row(task, "numpy", timed(numpy_run, args.repeat), note=f"the same equations by hand, solve_ivp rtol {rtol:g}; "
            f"|q - vmscap's| <= {diff:.1e}")
    for capture in ("pinv", "weld", "hinge"):
        row(f"impact map ({capture})", "vmscap", timed(lambda: sc.impact(capture), args.repeat * 10))
        row(f"impact map ({capture})", "numpy", timed(lambda: base.numpy_impact(sc, capture), args.repeat * 10))

    # 10 s of controlled motion: weld capture, theta0, q1, q2 actuated, the controller's mass a guess
    control = controller_with_guess(sc, GUESS)
    ref = sc.with_simulation(rtol=1e-13, atol=1e-15).run(control=control)
    x_ref = np.concatenate([ref.q[-1], ref.v[-1]])

    def ours(rtol):
        *_, Q, V = sc.with_simulation(rtol=rtol, atol=rtol * 1e-2).run(control=control)
        return np.concatenate([Q[-1], V[-1]])

    task = f"10 s controlled motion (err<={ACCURACY:g})"
    rtol, err = loosest(ours, x_ref)
    fast = sc.with_simulation(rtol=rtol, atol=rtol * 1e-2)
    row(task, "vmscap", timed(lambda: fast.run(control=control), args.repeat), note=f"rtol {rtol:g}, error {err:.1e}")
    x0 = np.concatenate([ref.q[0], ref.v[0]])
    numpy_rhs = base.numpy_loop(sc, GUESS)

    def numpy_run(rtol):
        pdot = base.numpy_impact(sc, "weld")
        y = solve_ivp(numpy_rhs, (0, 10), np.concatenate([sc.p0, pdot]), method="DOP853", t_eval=t, rtol=rtol,
                      atol=rtol * 1e-2).y
        return y[:, -1]

    rtol, err = loosest(numpy_run, x_ref)
    row(task, "numpy", timed(lambda: numpy_run(rtol), args.repeat), note=f"solve_ivp rtol {rtol:g}, error {err:.1e}")
    if _mujoco_version():
        loop = base.MujocoLoop(sc, GUESS)
        rtol, err = loosest(lambda r: loop.simulate(x0, t, r)[-1], x_ref)
        row(task, "mujoco", timed(lambda: loop.simulate(x0, t, rtol), args.repeat),
            note=f"MuJoCo dynamics, solve_ivp rtol {rtol:g}, error {err:.1e}")
        err = float(np.max(np.abs(loop.rk4(x0, 10.0, 1e-3) - x_ref)))
        row(task, "mujoco RK4 1ms", timed(lambda: loop.rk4(x0, 10.0, 1e-3), max(1, args.repeat // 3)),
            note=f"torque held over each step: error {err:.1e}, not the accuracy asked")

    # one mass estimate per method (Simulation 1, weld, q1 and q2 measured, noise-free)
    meas = simulate_measurements(sc, GUESS)
    for method in METHODS:
        est = identify(sc, meas, GUESS, method)
        row(f"mass estimate: {method}", "vmscap", timed(lambda: identify(sc, meas, GUESS, method), args.repeat),
            note=f"{est.mass:.2f} kg")
    pinv = sc.with_simulation(capture="pinv")
    pinv_meas = simulate_measurements(pinv, GUESS)
    est = identify(pinv, pinv_meas, GUESS, "nonlinear")
    row("mass estimate: nonlinear (pinv)", "vmscap", timed(lambda: identify(pinv, pinv_meas, GUESS, "nonlinear"),
                                                          args.repeat), note=f"{est.mass:.2f} kg")
    for arm in ("ur5", "panda"):  # the 3D estimate: the 10 inertial parameters and the twist
        sc3 = vmscap.Scenario.load(scenarios / f"{arm}_capture.toml")
        meas3 = simulate_measurements(sc3, 300.0)
        est = identify(sc3, meas3, 300.0)
        row(f"3D estimate: 10 inertial + twist ({arm})", "vmscap",
            timed(lambda: identify(sc3, meas3, 300.0), max(1, args.repeat // 3)),
            note=f"{est.mass:.2f} kg (true {sc3.satellite.mass:g}), {est.details['model_runs']} model runs")
    start = identify(sc, meas, GUESS, "nonlinear").details["start"]
    data = np.column_stack([meas.channel("q1"), meas.channel("q2")])
    mass = base.numpy_identify(sc, meas.t, data, GUESS, start)
    row("mass estimate: nonlinear", "numpy", timed(lambda: base.numpy_identify(sc, meas.t, data, GUESS, start),
                                                    max(1, args.repeat // 3)),
        note=f"{mass:.2f} kg (least_squares from vmscap's start, not timed)")

    # detumbling (vmscap.detumble): the torque-limited QP law against (4.30), the minimum-time search
    # (the issue's goals: <= 1 s on the space robot at +-5 N m, <= 0.5 s on Vyas et al.'s system; the
    # first call warms crocoddyl's import, 0.2-0.7 s, outside the timed runs), and Vyas et al.'s system
    five = {"joint_torque_limit": 5.0}
    for label, case, law, options in (("space robot, joints 5 N m", "space_robot_capture", "qp", five),
                                      ("space robot, joints 5 N m", "space_robot_capture", "hold", five),
                                      ("space robot, joints 5 N m", "space_robot_capture", "optimal", five),
                                      ("Vyas et al. 2022, thrusters", "vyas_detumble", "qp", {}),
                                      ("Vyas et al. 2022, thrusters", "vyas_detumble", "optimal", {})):
        dsc = vmscap.Scenario.load(scenarios / f"{case}.toml")
        done = dsc.detumble(law, **options)
        row(f"detumble {law}: {label}", "vmscap", timed(lambda: dsc.detumble(law, **options), max(1, args.repeat // 3)),
            note=f"rest at {done.time_to_rest:.3g} s simulated (estimate {done.estimate:.3g} s)")

    # the goal: the qp law's 10 s run <= 2 x a hold run, both on the space robot over the same
    # simulated 10 s (settle = horizon: neither ends early), as a user calls them
    ten = {"joint_torque_limit": 5.0, "horizon": 10.0, "settle": 10.0}
    dsc = vmscap.Scenario.load(scenarios / "space_robot_capture.toml")
    pair = {law: timed(lambda law=law: dsc.detumble(law, **ten), max(1, args.repeat // 3)) for law in ("hold", "qp")}
    ratio = pair["qp"]["median"] / pair["hold"]["median"]
    row("detumble 10 s: space robot, hold", "vmscap", pair["hold"], note="(4.30) in the right-hand side, 1000 steps")
    row("detumble 10 s: space robot, qp", "vmscap", pair["qp"],
        note=f"qp / hold = {ratio:.2f} (goal <= 2): one proxsuite QP per 10 ms step")

    # a batch of capture cases: impact + 10 s response + nonlinear identification, sigma = 0.005 rad
    from vmscap import sweep

    with tempfile.TemporaryDirectory() as tmp:
        spec_path = Path(tmp) / "bench.toml"
        spec_path.write_text(f'scenario = "{vmscap.models_dir() / "scenarios" / "thesis_sim1_control.toml"}"\n'
                             f"[random]\nsamples = {args.cases}\nseed = 1\nmass = [1500.0, 4500.0]\n"
                             "guess_mass = [1500.0, 4500.0]\nx_O_dot = [0.8, 1.2]\n[identify]\nnoise = 0.005\n")
        spec = sweep.load_sweep(spec_path)
        workers = os.cpu_count() or 1
        start_time = time.perf_counter()
        summary = sweep.run(spec, Path(tmp) / "out", workers)
        wall = time.perf_counter() - start_time
    per_core = wall * workers / args.cases  # CPU time per case: comparable with one baseline process
    row("capture case (per core)", "vmscap", {"median": per_core, "min": per_core, "max": per_core},
        note=f"sweep of {args.cases} on {workers} workers: {1e3 * wall / args.cases:.1f} ms wall per case, "
             f"{summary['failed']} failed; 10 000 cases: {wall / args.cases * 1e4:.0f} s")

    def numpy_case():
        Q = base.numpy_simulate(sc, GUESS, t, 1e-8)
        rng = np.random.default_rng(0)
        base.numpy_identify(sc, t, Q[:, 3:5] + rng.normal(0, 0.005, (len(t), 2)), GUESS, start)

    row("capture case (per core)", "numpy", timed(numpy_case, 1), note="one case in one process")

    # capture planning (the targets: a 60 s window <= 2 s; the estimator on 30 s at 10 Hz <= 0.2 s)
    from vmscap.plan import estimate, simulate_poses

    robot = vmscap.Scenario.load(scenarios / "space_robot_capture.toml")
    poses = simulate_poses(robot, (0.0, 30.0), rate=10.0, noise=(0.002, 0.001), seed=1)
    row("plan: estimate 30 s of 10 Hz poses", "vmscap", timed(lambda: estimate(poses), max(1, args.repeat // 3)),
        note="batch SO(3) fit, 20 parameters, exact Jacobian")
    row("plan: space robot, 60 s window", "vmscap",
        timed(lambda: robot.plan_capture("impulse", (1.0, 61.0)), 1),
        note="grid x self-motion, refinement, approach flown and simulated")
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "bench.json").write_text(json.dumps({"machine": machine(), "rows": rows}, indent=1))
        (args.out / "bench.md").write_text(markdown(rows))


def markdown(rows) -> str:
    lines = [f"Machine: {machine()}", "", "| task | engine | median (ms) | min | max | ratio to vmscap | note |",
             "| --- | --- | ---: | ---: | ---: | ---: | --- |"]
    for r in rows:
        mine = next((x for x in rows if x["task"] == r["task"] and x["engine"] == "vmscap"), None)
        ratio = "" if r["engine"] == "vmscap" or mine is None else f"{r['median'] / mine['median']:.1f}"
        lines.append(f"| {r['task']} | {r['engine']} | {1e3 * r['median']:.3f} | {1e3 * r['min']:.3f} | "
                     f"{1e3 * r['max']:.3f} | {ratio} | {r.get('note', '')} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
