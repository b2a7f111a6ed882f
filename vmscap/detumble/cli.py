"""`vmscap detumble SCENARIO`: the options, and the command behind them (cli.py registers it)."""

from __future__ import annotations

from pathlib import Path

#: trajectory.json: the table's provenance, by which `vmscap replay trajectory.csv` finds the scenario
FILES = ("detumble.png", "trajectory.csv", "trajectory.json")


def add_parser(subs, numbers, scenario_argument) -> None:
    from ..config import CAPTURE_MODELS
    from ..config.actuation import ACTUATIONS
    from .laws import LAWS

    det = subs.add_parser("detumble", help="stop the captured satellite within the joints', base's and grasp's limits",
                          description="Detumble the captured satellite (a weld or a hinge): a law run in vmscap's "
                                      "integrator, its time to rest against the closed-form bound and the joint-momentum "
                                      "estimate.")
    scenario_argument(det, "the space robot, space_robot_capture.toml,")
    det.add_argument("--capture", choices=CAPTURE_MODELS, help="weld or hinge (default: the scenario's); on a hinge "
                     "hold and qp stop the arm only, optimal rigidises arm and hinge, aghili acts through the lever "
                     "(plane only)")
    det.add_argument("--law", default="qp", choices=LAWS, help="hold (4.30), qp (a torque-limited QP per step), aghili "
                     "(moment on the target opposing its momentum), optimal (crocoddyl's minimum time); default qp")
    det.add_argument("--actuation", choices=ACTUATIONS, help="the base's actuators (default: the scenario's [base] "
                     "actuation; wheels and thrusters need their limits there)")
    det.add_argument("--joint-torque-limit", type=numbers, metavar="TAU[,TAU...]",
                     help="N m, one value or one per arm joint (default: the URDF's effort limits)")
    det.add_argument("--grasp-moment-limit", type=float, metavar="N", help="bound on the grasp's moment, N m")
    det.add_argument("--grasp-force-limit", type=float, metavar="F", help="bound on the grasp's force, N")
    det.add_argument("--target", choices=("rigidise", "rest"), help="rigidise (stop the joint rates; the default with "
                     "an unactuated base) or rest (the base's rotation too: needs wheels or thrusters)")
    det.add_argument("--tolerance", type=float, default=1e-3, metavar="RATE",
                     help="end tolerance on the target's rates, rad/s (default 1e-3)")
    det.add_argument("--horizon", type=float, metavar="S", help="the longest run, s (default: 5 x the larger of the "
                     "estimate and the bound, at least 60 s); for --law optimal the horizon cap of its search")
    det.add_argument("--guess-mass", type=float, metavar="M", help="the satellite's mass inside the law, kg (default: "
                     "the true one): how far off it may be")
    det.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    det.add_argument("--out", type=Path, metavar="DIR", help="write detumble.png, trajectory.csv and its provenance "
                     "trajectory.json into DIR")
    det.add_argument("--replay", type=Path, metavar="HTML", help="write a self-contained HTML animation (meshcat)")
    det.add_argument("--force", action="store_true", help="overwrite existing files in --out and --replay")


def run(args, load, check_outputs, check_file, print_json, output_set) -> int:
    import numpy as np

    from ..provenance import write_sidecar

    check_outputs(args.out, FILES, args.force)
    check_file(args.replay, ".html", args.force)
    sc = load(args, "space_robot_capture.toml")
    limit = args.joint_torque_limit
    result = sc.detumble(args.law, actuation=args.actuation, joint_torque_limit=limit,
                         grasp_moment_limit=args.grasp_moment_limit, grasp_force_limit=args.grasp_force_limit,
                         tolerance=args.tolerance, target=args.target, guess_mass=args.guess_mass,
                         horizon=args.horizon)
    written = []
    with output_set() as files:
        if args.out is not None:
            result.plot(files.path(args.out / "detumble.png"))
            traj = result.trajectory()
            traj.to_csv(files.path(args.out / "trajectory.csv"))
            # without it, `replay trajectory.csv` took the default scenario, whose columns Vyas's
            # three-joint table also holds, and animated the thesis's robot
            write_sidecar(files.path(args.out / "trajectory.json"), traj, traj.columns()[0],
                          table=args.out / "trajectory.csv")
            written += [str(args.out / n) for n in FILES]
        if args.replay is not None:
            result.replay(files.path(args.replay), title=f"{sc.spec.path.name}: detumble, law {result.law}")
            written.append(str(args.replay))
    out = result.to_dict()
    out["files"] = written
    if args.json:
        print_json(out)
        return 0
    bound = "none" if out["bound"] is None else f"{out['bound']:.4g} s"
    print(f"law {out['law']}, actuation {out['actuation']}, target {out['target']} (tolerance {out['tolerance']:g} rad/s)")
    print(f"time to rest         {out['time_to_rest']:.4g} s   (bound {bound}; joint-momentum estimate "
          f"{out['estimate']:.4g} s)")
    print(f"peak joint torque    {', '.join(f'{v:.4g}' for v in out['peak_joint_torque'].values())} N m "
          f"(limits {', '.join(f'{v:.4g}' for v in out['joint_torque_limit'].values())})")
    print(f"peak grasp wrench    {out['peak_grasp_force']:.4g} N, {out['peak_grasp_moment']:.4g} N m")
    print(f"angular momentum     {np.round(out['angular_momentum']['before'], 6)} -> "
          f"{np.round(out['angular_momentum']['after'], 6)} N m s (body + wheels)")
    print(f"satellite spin after {np.array(out['final_satellite_angular_velocity'])} rad/s (world)")
    if "final_hinge_rates" in out:
        print(f"hinge rates after    {np.array(out['final_hinge_rates'])} rad/s (the satellite on its hinge)")
    print(f"solve {out['solve_s']:.3g} s of {out['wall_s']:.3g} s")
    for path in written:
        print(f"wrote {path}")
    return 0
