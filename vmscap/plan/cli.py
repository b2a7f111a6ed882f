"""`vmscap plan`: its options and its command (`vmscap.cli` registers both)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import UserError


def add_parser(subs, numbers, capture_models) -> None:
    pln = subs.add_parser("plan", help="choose when and in which arm configuration to grasp the tumbling satellite",
                          description="Predict the satellite's torque-free tumble (from the scenario, or estimated from "
                                      "pose measurements), search grasp instants in --window and the arm's self-motion "
                                      "for the capture that minimises --objective, plan the arm's approach (the base "
                                      "reacting), simulate it and compare the impact with the prediction and with the "
                                      "scenario's own capture.")
    pln.add_argument("scenario", help="scenario TOML (its state is t = 0; its own capture is the 'shipped' one)")
    pln.add_argument("--objective", default=None, metavar="NAME[=W],...",
                     help="impulse, base-rate, joint-rate, energy, or a weighted sum e.g. impulse=1,base-rate=100 "
                          "(default: the scenario's [plan] objective, else impulse)")
    pln.add_argument("--window", type=numbers, default=None, metavar="T0,T1",
                     help="grasp instants to search, s from the scenario's t = 0 (default: [plan] window, else 1,20)")
    pln.add_argument("--capture", choices=capture_models, help="capture model (default: the scenario's)")
    pln.add_argument("--restitution", type=float, metavar="E", help="coefficient of restitution in [0, 1]")
    pln.add_argument("--measurements", type=Path, metavar="FILE",
                     help="pose measurements of the satellite, CSV with t,x_O,y_O,z_O,qx_O,qy_O,qz_O,qw_O (the plane: "
                          "t,x_O,y_O,theta_O), by name")
    pln.add_argument("--noise", type=numbers, metavar="SP,SA",
                     help="pose noise: position m, attitude rad; without --measurements, simulate such measurements "
                          "from the scenario over --measure at --rate")
    pln.add_argument("--measure", type=numbers, default=None, metavar="T0,T1",
                     help="window of the simulated measurements (default: 0 to the planning window's start)")
    pln.add_argument("--rate", type=float, default=None, metavar="HZ", help="rate of the simulated measurements (10)")
    pln.add_argument("--seed", type=int, default=None, metavar="S", help="seed of the simulated noise")
    pln.add_argument("--self-motion", action=argparse.BooleanOptionalAction, default=None,
                     help="search the redundant arm's self-motion (default: when the arm is redundant)")
    pln.add_argument("--soft", action="store_true", help="end the approach at the grasp frame's velocity (soft capture)")
    pln.add_argument("--samples", type=int, default=None, metavar="N", help="grasp instants on the grid (default ~1 per s)")
    pln.add_argument("--out", type=Path, metavar="DIR", help="write plan.json and landscape.png (and measurements.csv) in DIR")
    pln.add_argument("--replay", type=Path, metavar="HTML", help="write approach, impact and post-capture as an HTML animation")
    pln.add_argument("--force", action="store_true", help="overwrite existing files")
    pln.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def run(args, load, print_json, check_outputs, check_file, output_set) -> int:
    from ..config import as_count
    from ..config.spec import plan_samples
    from .measure import check_noise, read_poses, simulate_poses
    from .planner import check_window

    sc = load(args)
    from ..config import PlanSpec

    spec = sc.spec.plan or PlanSpec()
    window = check_window(args.window if args.window is not None else spec.window)
    if args.seed is not None:
        as_count(None, "--seed", args.seed, 0, 2**63 - 1)
    if args.samples is not None:
        plan_samples(None, "--samples", args.samples)
    noise = check_noise(args.noise) if args.noise is not None else None
    check_outputs(args.out, ("plan.json", "landscape.png", "measurements.csv"), args.force)
    check_file(args.replay, ".html", args.force)
    meas = None
    shaping = [o for o, v in (("--seed", args.seed), ("--measure", args.measure), ("--rate", args.rate)) if v is not None]
    if args.measurements is not None:
        if shaping:
            raise UserError(f"{shaping[0]}: shapes simulated measurements; it cannot go with --measurements")
        meas = read_poses(args.measurements, sc.kinematics)
    elif noise is not None:
        span = args.measure if args.measure is not None else (0.0, window[0])
        meas = simulate_poses(sc, span, 10.0 if args.rate is None else args.rate, noise, args.seed)
    elif shaping:  # it was ignored: the plan ran on the scenario's exact state
        raise UserError(f"{shaping[0]}: shapes simulated measurements, which --noise SP,SA asks for")
    plan = sc.plan_capture(args.objective, window, capture=args.capture, restitution=args.restitution, measurements=meas,
                           noise=noise, self_motion=args.self_motion, soft=args.soft or None, samples=args.samples)
    result = plan.to_dict()
    with output_set() as files:
        written = []
        if args.out is not None:
            import json

            out = files.folder(args.out)
            (out / "plan.json").write_text(json.dumps(result, allow_nan=False, indent=1) + "\n")
            plan.plot(out / "landscape.png")
            written += [args.out / "plan.json", args.out / "landscape.png"]
            if meas is not None and args.measurements is None:
                meas.to_csv(out / "measurements.csv")
                written.append(args.out / "measurements.csv")
        if args.replay is not None:
            plan.replay(files.path(args.replay))
            written.append(args.replay)
    result["files"] = [str(p) for p in written]
    if args.json:
        print_json(result)
        return 0
    for name in ("shipped", "predicted", "simulated"):
        block = result[name]
        if block is None:
            continue
        print(f"{name:10s} impulse {block['impulse_norm']:.4g} N s, base rate {block['base_rate_after']:.4g} rad/s, "
              f"max joint rate {block['max_joint_rate_after']:.4g} rad/s, energy lost {block['energy_loss']:.4g} J")
    arm = ", ".join(f"{x:.4f}" for x in plan.arm_position)
    print(f"planned    grasp at t = {plan.grasp_time:.4g} s ({plan.objective}); arm [{arm}]")
    print(f"solved in  {plan.solve_s:.2f} s")
    for p in written:
        print(f"wrote {p}")
    return 0
