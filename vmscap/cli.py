"""The `vmscap` command: parse, call the Python API, print JSON or a summary, write files.

User errors print one line on stderr and exit 2; "not identifiable" exits 3; internal errors 1.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from .config import CAPTURE_MODELS
from .errors import UserError, VmscapError


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as every other user error
        raise UserError(f"{self.prog}: {message}")


def _common(sub: argparse.ArgumentParser) -> None:
    sub.add_argument("scenario", nargs="?", default=None,
                     help="scenario TOML file (default: the thesis's Simulation 1, shipped with vmscap)")
    sub.add_argument("--capture", choices=CAPTURE_MODELS, help="capture model (default: the scenario's)")
    sub.add_argument("--restitution", type=float, metavar="E", help="coefficient of restitution in [0, 1] (weld, hinge)")
    sub.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="vmscap", description="Dynamics of a space robot capturing a tumbling satellite.")
    from . import __version__

    parser.add_argument("--version", action="version", version=f"vmscap {__version__}")
    subs = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    imp = subs.add_parser("impact", help="velocities, impulse, energy and momenta across the impact")
    _common(imp)

    sim = subs.add_parser("simulate", help="impact, then the post-capture motion")
    _common(sim)
    sim.add_argument("--duration", type=float, metavar="T", help="seconds after the impact (default: the scenario's)")
    sim.add_argument("--out", type=Path, metavar="DIR",
                     help="write trajectory.csv and coordinates.png (and torques.png, or damping.png with several "
                          "damping ratios) into DIR")
    sim.add_argument("--force", action="store_true", help="overwrite existing files in --out and --replay")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.add_argument("--replay", type=Path, metavar="HTML",
                     help="write a self-contained HTML animation (meshcat) of the motion; opens with no server")
    ctl = sim.add_argument_group("control (eq. 4.30; default: the scenario's [control] table, if any)")
    ctl.add_argument("--no-control", action="store_true", help="free motion, even if the scenario has [control]")
    ctl.add_argument("--actuated", type=names, metavar="NAMES", help="actuated coordinates, comma-separated: theta0,q1,q2")
    ctl.add_argument("--kp", type=float, metavar="KP", help="proportional gain K_p (> 0)")
    ctl.add_argument("--damping-ratio", type=numbers, metavar="XI[,XI...]",
                     help="damping ratio xi >= 0, K_d = 2 xi sqrt(K_p); several values compare runs (Figs 4.5, 4.6)")
    ctl.add_argument("--guess-mass", type=float, metavar="M", help="satellite mass inside the controller, kg (> 0)")

    from .identify import METHODS

    idf = subs.add_parser("identify", help="recover the satellite's mass and pre-impact velocity from joint motion",
                          description="Identify the satellite's mass and pre-impact velocity from the joint angles "
                                      "after the capture: simulated from the scenario (plant with its true mass, "
                                      "controller with --guess-mass), or read from --data.")
    idf.add_argument("scenario", nargs="?", default=None,
                     help="scenario TOML with a [control] table (default: the thesis's Simulation 1 with control)")
    idf.add_argument("--guess-mass", type=float, metavar="M",
                     help="satellite mass inside the controller that ran, kg (default: the scenario's control.guess_mass)")
    idf.add_argument("--method", default="nonlinear", choices=METHODS, help="identification method (default: nonlinear)")
    idf.add_argument("--capture", choices=CAPTURE_MODELS, help="capture model of the data and of the fit (default: the scenario's)")
    idf.add_argument("--data", type=Path, metavar="FILE", help="measured joint angles, CSV with header t,q1,q2,... (t from 0)")
    idf.add_argument("--noise", type=float, default=0.0, metavar="SIGMA", help="white noise added to simulated data, rad")
    idf.add_argument("--seed", type=int, default=None, metavar="S", help="seed of the noise")
    idf.add_argument("--channels", type=names, metavar="NAMES",
                     help="simulated channels, e.g. q1,q2 (default: the actuated arm joints) or x_b,y_b,theta0,q1,q2")
    idf.add_argument("--points", type=int, default=5, metavar="NP", help="N_p of coupled-discrete (default 5)")
    idf.add_argument("--initial-rates", choices=("data", "fit"), default="data",
                     help="linearised methods: read the rates at t = 0 off the data (the thesis) or fit them")
    idf.add_argument("--resolution", type=float, default=1e-5, metavar="RAD",
                     help="sensor resolution: motion below 10 x max(noise, resolution) is no information (default 1e-5)")
    idf.add_argument("--save-data", type=Path, metavar="FILE", help="write the simulated measurements as CSV")
    idf.add_argument("--json", action="store_true", help="print one JSON object on stdout")

    mds = subs.add_parser("modes", help="natural frequencies and mode shapes of the flexible links (§4.2)")
    mds.add_argument("scenario", help="scenario TOML with a [flexible] table")
    mds.add_argument("--modes", type=int, metavar="N", help="modes per link (default: the scenario's flexible.modes)")
    mds.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    mds.add_argument("--urdf", type=Path, metavar="FILE",
                     help="write the flexible VMS (the [flexible] table's model) as a plain URDF, springs included")
    mds.add_argument("--force", action="store_true", help="overwrite --urdf")

    swp = subs.add_parser("sweep", help="many capture cases (a grid or a random sample): impact, response, identification",
                          description="Run a sweep file's cases, each an impact, the controlled response and an "
                                      "identification, into DIR/sweep.csv. Run again on the same DIR, a sweep that "
                                      "was stopped or killed resumes where it was.")
    swp.add_argument("spec", type=Path, help="sweep TOML file (see models/sweeps/)")
    swp.add_argument("--out", type=Path, required=True, metavar="DIR", help="folder of the results (resumed if it holds this sweep)")
    swp.add_argument("--workers", type=int, default=None, metavar="N", help="local worker processes (default: the CPU count)")
    swp.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask cluster, e.g. tcp://10.0.0.5:8786")
    swp.add_argument("--force", action="store_true", help="start again, discarding the cases DIR holds")
    swp.add_argument("--quiet", action="store_true", help="no progress bar")
    swp.add_argument("--json", action="store_true", help="print a JSON summary on stdout")

    rpl = subs.add_parser("replay", help="animate a trajectory CSV in the browser (meshcat)")
    rpl.add_argument("trajectory", type=Path, help="trajectory.csv written by `vmscap simulate --out`")
    rpl.add_argument("scenario", nargs="?", default=None, help="the scenario that made it (default: Simulation 1)")
    rpl.add_argument("--out", type=Path, metavar="HTML", help="write a self-contained HTML file")
    rpl.add_argument("--serve", action="store_true",
                     help="play it on a live meshcat server bound to 127.0.0.1; prints the URL; Ctrl-C stops it")
    rpl.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    rpl.add_argument("--json", action="store_true", help="print one JSON object on stdout")

    rep = subs.add_parser("reproduce", help="the thesis's Tables 6.1 and 6.2, computed again, beside its values")
    rep.add_argument("--out", type=Path, required=True, metavar="DIR",
                     help="write index.md, the tables (tables.md, table_6_1.csv, table_6_2.csv) and the figures (PNG)")
    rep.add_argument("--no-figures", action="store_true", help="the tables only")
    rep.add_argument("--force", action="store_true", help="overwrite existing files in --out")
    rep.add_argument("--quiet", action="store_true", help="no progress bar")
    rep.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    return parser


def numbers(text: str) -> list[float]:
    """A comma-separated list of numbers."""
    return [float(x) for x in text.split(",")]


def names(text: str) -> list[str]:
    """A comma-separated list of names."""
    return [x.strip() for x in text.split(",")]


def _load(args):
    """The scenario, after the command-line overrides have been checked as the file's values are."""
    from .config import check_simulation_value
    from .scenario import Scenario

    for key in ("capture", "restitution", "duration"):
        value = getattr(args, key, None)
        if value is not None:
            check_simulation_value(None, key, value, label="--" + key)
    sc = Scenario.load(args.scenario)
    if args.command not in ("impact", "simulate", "replay"):
        planar_only(sc, args.command)
    return sc


def _planar_class():
    from .scenario import Scenario

    return Scenario


def simulate3d_command(args, sc) -> int:
    """`vmscap simulate` on a 3D scenario: the impact, then the captured system free or with the
    arm held by computed torque ([control], or --kp/--damping-ratio/--guess-mass), the base free."""
    from .space.motion import guessed_inertia, simulate3d, summary3d, trajectory_csv

    if args.actuated or (args.damping_ratio and len(args.damping_ratio) > 1):
        raise UserError(f"{sc.spec.path}: a 3D scenario: --actuated (the arm's joints are actuated) and several "
                        "--damping-ratio values handle planar scenarios only so far")
    control = None
    if not args.no_control and (sc.spec.control is not None or args.kp or args.damping_ratio or args.guess_mass):
        base = sc.spec.control or {"kp": 1.0, "damping_ratio": 1.0, "guess_mass": None}
        guess = args.guess_mass if args.guess_mass is not None else base["guess_mass"]
        if guess is not None and not guess > 0:
            raise UserError(f"--guess-mass = {guess}: expected a number > 0")
        control = {"kp": args.kp or base["kp"],
                   "damping_ratio": args.damping_ratio[0] if args.damping_ratio else base["damping_ratio"],
                   "guess": guessed_inertia(sc, guess)}
    _check_outputs(args.out, ["trajectory.csv"], args.force)
    _check_file(args.replay, ".html", args.force)
    settings = {k: v for k, v in sc.spec.simulation.items() if k in ("output_step", "rtol", "atol")}
    duration = args.duration or sc.spec.simulation.get("duration", 10.0)
    t, Q, V, tree, hit = simulate3d(sc, args.capture, duration=duration, control=control, **settings)
    result = summary3d(sc, tree, t, Q, V, hit)
    written = []
    if args.out is not None:
        from .safeio import atomic_write

        written.append(str(atomic_write(args.out / "trajectory.csv", trajectory_csv(tree, t, Q, V))))
    if args.replay is not None:
        from .replay import write_html
        from .space.motion import replay_motion

        title = f"{sc.spec.path.name}: {hit.capture} capture" + (", arm controlled" if control else ", free")
        written.append(str(write_html(replay_motion(sc, tree, t, Q), sc.system, args.replay, title=title)))
    if args.json:
        if control is not None:
            result["control"] = {"actuated": list(sc.vms_model.arm_joints), "kp": control["kp"],
                                 "damping_ratio": control["damping_ratio"],
                                 "guess_mass": sc.satellite.mass if control["guess"] is None else control["guess"].mass}
        print(json.dumps({"capture": hit.capture, **result, "files": written}))
        return 0
    _print_impact(hit, sc)
    print(f"after {t[-1]:g} s   q = {_vec(Q[-1, :sc.system.nq_vms])}")
    for path in written:
        print(f"wrote {path}")
    return 0


def planar_only(sc, command: str):
    """3D scenarios run `vmscap impact` so far; the other commands say so in one line."""
    from .scenario import Scenario

    if not isinstance(sc, Scenario):
        raise UserError(f"{sc.spec.path}: a 3D scenario: `vmscap {command}` handles planar scenarios only so far; "
                        "`vmscap impact` and the Python API (vmscap.space) handle 3D")
    return sc


def _vec(x) -> str:
    return "[" + ", ".join(f"{v: .6g}" for v in x) + "]"


def _print_impact(hit, sc) -> None:
    print(f"capture model        {hit.capture} (restitution {hit.restitution:g})")
    print(f"VMS velocity after   {_vec(hit.vms_velocity)}   ({', '.join(sc.velocity_names)})")
    print(f"satellite vel. after {_vec(hit.satellite_velocity)}   ({', '.join(sc.SATELLITE_VELOCITY)})")
    print(f"impulse on the VMS   {_vec(hit.impulse)}")
    ke = hit.kinetic_energy
    print(f"kinetic energy       {ke.before:.6g} J -> {ke.after:.6g} J (loss {hit.energy_loss:.6g} J)")
    print(f"linear momentum      {_vec(hit.linear_momentum.before)} -> {_vec(hit.linear_momentum.after)} N s")
    print(f"angular momentum     {_vec(hit.angular_momentum.before)} -> {_vec(hit.angular_momentum.after)} N m s")


def cmd_impact(args) -> int:
    sc = _load(args)
    hit = sc.impact(capture=args.capture, restitution=args.restitution)
    if args.json:
        print(json.dumps(hit.to_dict()))
    else:
        _print_impact(hit, sc)
    return 0


def _check_outputs(out: Path | None, names, force: bool) -> None:
    if out is None:
        return
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    clash = [n for n in names if (out / n).exists()]
    if clash and not force:
        raise UserError(f"--out {out}: {clash[0]} exists; use --force to overwrite")


def _run_summary(traj) -> dict:
    out = {
        "t_final": float(traj.t[-1]),
        "final_vms_position": traj.p[-1].tolist(),
        "final_vms_velocity": traj.pdot[-1].tolist(),
        "final_satellite_position": traj.psi[-1].tolist(),
        "final_satellite_velocity": traj.psidot[-1].tolist(),
        "kinetic_energy": {"initial": float(traj.kinetic_energy[0]), "final": float(traj.kinetic_energy[-1])},
    }
    if traj.torque is not None:
        peaks = traj.peaks()
        out["peak_deviation"] = {name: dev for name, (dev, _) in peaks.items()}
        out["peak_time"] = {name: t for name, (_, t) in peaks.items()}
    return out


def _control_options(args) -> dict:
    return {"actuated": args.actuated, "kp": args.kp, "guess_mass": args.guess_mass}


def _check_file(path: Path | None, suffix: str, force: bool) -> None:
    if path is None:
        return
    if path.suffix.lower() != suffix:
        raise UserError(f"{path}: expected a {suffix} file name")
    if path.exists() and not force:
        raise UserError(f"{path}: exists; use --force to overwrite")


def _title(sc, traj) -> str:
    name = sc.spec.path.name if sc.spec.path is not None else "scenario"
    return f"{name}: {traj.capture} capture, {traj.t[-1]:g} s" + (", controlled" if traj.torque is not None else "")


def cmd_replay(args) -> int:
    from .trajectory import read_csv

    if args.out is None and not args.serve:
        raise UserError("replay: give --out FILE.html or --serve")
    _check_file(args.out, ".html", args.force)
    sc = _load(args)
    if not isinstance(sc, _planar_class()):
        from .space.motion import read_trajectory_csv

        traj = read_trajectory_csv(args.trajectory, sc)
    else:
        traj = read_csv(args.trajectory, sc.vms.coordinate_names)
    if args.serve:
        from .replay import serve

        def ready(url):
            print(f"serving {url} (127.0.0.1 only); Ctrl-C stops", flush=True)

        serve(traj, sc.system, on_ready=ready)
        print("stopped", flush=True)
        return 0
    if isinstance(sc, _planar_class()):
        path = traj.replay(args.out, sc.system, title=f"{args.trajectory.name} ({_title(sc, traj)})")
    else:
        from .replay import write_html

        path = write_html(traj, sc.system, args.out, title=f"{args.trajectory.name} ({sc.spec.path.name})")
    if args.json:
        print(json.dumps({"files": [str(path)], "frames": min(len(traj.t), 400), "t_final": float(traj.t[-1])}))
    else:
        print(f"wrote {path}")
    return 0


def cmd_simulate(args) -> int:
    ratios = args.damping_ratio or [None]
    several = len(ratios) > 1
    control_asked = any(v is not None for v in _control_options(args).values()) or args.damping_ratio
    if args.no_control and control_asked:
        raise UserError("--no-control cannot be combined with --actuated, --kp, --damping-ratio or --guess-mass")
    sc = _load(args)
    if not isinstance(sc, _planar_class()):
        return simulate3d_command(args, sc)
    if not args.no_control:
        sc = sc.with_control(**_control_options(args))
    controlled = not args.no_control and sc.spec.control is not None
    if several and not controlled:
        raise UserError("--damping-ratio with several values needs a controller: add [control] or --actuated")
    tags = [f"_xi{xi:g}" if several else "" for xi in ratios]
    csvs = [f"trajectory{tag}.csv" for tag in tags]
    plots = ["damping.png" if several else "coordinates.png"] + (["torques.png"] if controlled else [])
    _check_outputs(args.out, csvs + plots, args.force)
    _check_file(args.replay, ".html", args.force)
    runs = []
    duration = args.duration or sc.spec.simulation.duration
    with progress_bar(round(duration * len(ratios), 6), args.quiet, "simulate") as bar:
        for k, xi in enumerate(ratios):
            case = sc.with_control(damping_ratio=xi) if controlled else sc
            advance = lambda t, k=k: bar.update(max(0.0, k * duration + t - bar.n))  # noqa: E731
            runs.append(case.simulate(capture=args.capture, duration=args.duration, restitution=args.restitution,
                                      control=None if controlled else False, progress=advance))
    labels = [rf"$\xi$ = {xi:g}" for xi in ratios] if several else None
    written = []
    if args.out is not None:
        from .figures import plot_coordinates, plot_torques

        written += [str(traj.to_csv(args.out / name)) for traj, name in zip(runs, csvs)]
        title = "Damping-ratio comparison (Figs 4.5, 4.6)" if several else "Displacement from the capture configuration"
        written.append(str(plot_coordinates(runs, args.out / plots[0], labels, title=title)))
        if controlled:
            written.append(str(plot_torques(runs, args.out / "torques.png", labels)))
    first = runs[0]
    if args.replay is not None:
        written.append(str(first.replay(args.replay, sc.system, title=_title(sc, first))))
    if args.json:
        result = {"capture": first.capture, "coordinates": list(first.coordinate_names),
                  "elastic_coordinates": list(sc.vms.built.elastic), **_run_summary(first),
                  "impact": first.impact.to_dict()}
        if controlled:
            c = sc.spec.control
            result["control"] = {"actuated": list(c.actuated), "kp": c.kp, "damping_ratio": c.damping_ratio,
                                 "guess_mass": c.guess_mass if c.guess_mass is not None else sc.satellite.mass,
                                 "model": c.model or first.capture}
        if several:
            result["runs"] = [{"damping_ratio": xi, **_run_summary(t)} for xi, t in zip(ratios, runs)]
        result["files"] = written
        print(json.dumps(result))
    else:
        _print_impact(first.impact, sc)
        for xi, traj in zip(ratios, runs):
            head = f"xi = {xi:g}: " if several else ""
            print(f"{head}after {traj.t[-1]:g} s   p = {_vec(traj.p[-1])}")
            if traj.torque is not None:
                for name, (dev, t) in traj.peaks().items():
                    print(f"    {name:8s} peak deviation {dev: .6g} at t = {t:.4g} s")
        for path in written:
            print(f"wrote {path}")
    return 0


def cmd_identify(args) -> int:
    from .identify import identify, read_csv, simulate_measurements
    from .identify.data import check_guess
    from .scenario import Scenario

    if args.noise < 0 or args.noise != args.noise:
        raise UserError(f"--noise = {args.noise}: expected a number >= 0")
    if args.points < 1:
        raise UserError(f"--points = {args.points}: expected an integer >= 1")
    if args.data is not None and (args.noise or args.seed is not None or args.channels):
        raise UserError("--noise, --seed and --channels shape simulated data; they cannot go with --data")
    if args.save_data is not None and args.save_data.exists():
        raise UserError(f"--save-data {args.save_data}: exists; remove it first")
    from .models import models_dir

    path = args.scenario or (models_dir() / "scenarios" / "thesis_sim1_control.toml")
    sc = Scenario.load(path)
    if not isinstance(sc, Scenario):
        return identify3d_command(args, sc)
    if args.capture:
        sc = sc.with_simulation(capture=args.capture)
    control = sc.spec.control
    if control is None:
        raise UserError(f"{path}: identification needs the controller that ran: add a [control] table")
    guess = args.guess_mass if args.guess_mass is not None else control.guess_mass
    if guess is None:
        raise UserError(f"{path}: give --guess-mass (the satellite mass inside the controller), or control.guess_mass")
    guess = check_guess(guess)
    if args.data is not None:
        meas = read_csv(args.data, sc)
    else:
        meas = simulate_measurements(sc, guess, channels=args.channels, noise=args.noise, seed=args.seed)
        if args.save_data is not None:
            meas.to_csv(args.save_data)
    if not args.resolution > 0:
        raise UserError(f"--resolution = {args.resolution}: expected a number > 0")
    est = identify(sc, meas, guess, args.method, points=args.points, initial_rates=args.initial_rates,
                   resolution=args.resolution)
    result = est.to_dict()
    result["guess_mass"] = guess
    result["data"] = meas.source
    if meas.truth is not None:
        result["truth"] = meas.truth
        result["mass_error"] = (est.mass - meas.truth["mass"]) / meas.truth["mass"]
    if args.json:
        print(json.dumps(result))
        return 0
    std = "" if est.mass_std is None else f" +- {est.mass_std:.4g}"
    print(f"method      {est.method} ({est.details.get('capture', sc.spec.simulation.capture)} capture, guess {guess:g} kg)")
    print(f"mass        {est.mass:.6g}{std} kg" + ("" if meas.truth is None else
                                                 f"   (true {meas.truth['mass']:g} kg, error {100 * result['mass_error']:+.4f} %)"))
    for name, value, s_, ok in zip(("x_O-dot", "y_O-dot", "theta_O-dot"), est.velocity.values, est.velocity.std,
                                   est.velocity.observable.values()):
        text = "not observable" if not ok else f"{value: .6g}" + ("" if s_ is None else f" +- {s_:.3g}")
        print(f"{name:11s} {text}")
    if est.velocity.note:
        print(f"note        {est.velocity.note}")
    print(f"wall time   {est.wall_s * 1000:.1f} ms")
    return 0


def identify3d_command(args, sc) -> int:
    """`vmscap identify` on a 3D scenario: the satellite's 10 inertial parameters and its twist."""
    import time

    from .space.identify import PARAMS, identify3d, measure3d
    from .space.motion import guessed_inertia

    if args.data is not None or args.channels or args.method != "nonlinear":
        raise UserError(f"{sc.spec.path}: a 3D scenario: identification is `nonlinear` on simulated data so far "
                        "(no --data, --channels or other --method)")
    guess_mass = args.guess_mass if args.guess_mass is not None else (sc.spec.control or {}).get("guess_mass")
    if guess_mass is None:
        raise UserError(f"{sc.spec.path}: give --guess-mass (the satellite mass inside the controller), or control.guess_mass")
    if not guess_mass > 0:
        raise UserError(f"--guess-mass = {guess_mass}: expected a number > 0")
    if args.noise < 0:
        raise UserError(f"--noise = {args.noise}: expected a number >= 0")
    guess = guessed_inertia(sc, guess_mass)
    t, Y = measure3d(sc, guess, noise=args.noise, seed=args.seed, capture=args.capture)
    start = time.perf_counter()
    est = identify3d(sc, t, Y, guess, capture=args.capture)
    wall = time.perf_counter() - start
    true = sc.satellite.model.inertias[1]
    std = [None if not np.isfinite(x) else float(x) for x in est.std]
    result = {"method": "nonlinear", "mass": float(est.theta[0]), "mass_std": std[0],
              "satellite_velocity": est.theta[10:].tolist(), "satellite_velocity_std": std[10:],
              "observable": {k: est.identifiable[k] for k in PARAMS[10:]},
              "center_of_mass": est.inertia.lever.tolist(), "inertia": est.inertia.inertia.tolist(),
              "inertial_parameters": est.theta[:10].tolist(), "inertial_parameters_std": std[:10],
              "identifiable": {k: est.identifiable[k] for k in PARAMS[:10]}, "guess_mass": guess_mass,
              "truth": {"mass": true.mass, "satellite_velocity": sc.satellite_twist.tolist(),
                        "inertia": true.inertia.tolist(), "center_of_mass": true.lever.tolist()},
              "mass_error": float((est.theta[0] - true.mass) / true.mass), "wall_s": wall}
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"mass        {result['mass']:.6g} kg   (true {true.mass:g} kg, error {100 * result['mass_error']:+.4f} %)")
    print(f"centre      {_vec(est.inertia.lever)} m")
    print(f"inertia     {_vec(est.inertia.inertia.ravel())} kg m^2 (row by row)")
    print(f"twist       {_vec(est.theta[10:])}   (v, omega, world axes)")
    hidden = [k for k, ok in est.identifiable.items() if not ok]
    if hidden:
        print(f"not identifiable: {', '.join(hidden)}")
    print(f"wall time   {wall:.1f} s")
    return 0


def progress_bar(total: int, quiet: bool, desc: str):
    """A tqdm bar on a terminal's stderr; nothing when --quiet or not on a terminal."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, disable=quiet or not sys.stderr.isatty(), file=sys.stderr, leave=False,
                bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} [{elapsed}<{remaining}]")


def cmd_reproduce(args) -> int:
    from . import reproduce

    _check_outputs(args.out, (*reproduce.TABLE_FILES, "index.md"), args.force)
    ticks = 2 * len(reproduce.GUESSES) + (0 if args.no_figures else reproduce.FIGURE_TICKS)
    with progress_bar(ticks, args.quiet, "reproduce") as bar:
        rows = reproduce.mass_tables(progress=lambda: bar.update(1))
        written = [str(p) for p in reproduce.write(args.out, rows)]
        index = [] if args.no_figures else reproduce.figures(args.out, progress=lambda: bar.update(1))
    written += [str(args.out / name) for _, name, _ in index]
    from .safeio import atomic_write

    written.append(str(atomic_write(args.out / "index.md", reproduce.index_markdown(index))))
    worst = max(abs(r.deviation) for r in rows)
    worst_nl = max(abs(r.nonlinear_error) for r in rows)
    if args.json:
        print(json.dumps({"rows": [dict(zip(reproduce.HEADER, reproduce._values(r)), simulation=r.simulation)
                                   for r in rows], "max_deviation": worst, "max_nonlinear_error": worst_nl,
                          "files": written}))
    else:
        print(reproduce.to_markdown(rows))
        print(f"largest deviation from the thesis's discrete column: {100 * worst:.3f} %; "
              f"largest nonlinear error: {100 * worst_nl:.1e} %")
        for path in written:
            print(f"wrote {path}")
    return 0


def cmd_modes(args) -> int:
    from .config import parse_flexible
    from .modes import link_beams, modes
    from .scenario import Scenario

    sc = planar_only(Scenario.load(args.scenario), "modes")
    if sc.spec.flexible is None:
        raise UserError(f"{args.scenario}: no [flexible] table: give the links' flexural_rigidity and linear_density")
    flexible = sc.spec.flexible
    if args.modes is not None:  # the same model as flexible.modes = N in the file
        from dataclasses import replace

        overrides = {**flexible.__dict__, "modes": args.modes}
        flexible = parse_flexible(overrides, sc.spec.path, {"modes": "--modes"})
        sc = Scenario.from_spec(replace(sc.spec, flexible=flexible))
    from .elastic import elastic_frequencies
    from .engine import PlanarVMS
    from .models import build_vms

    rigid = PlanarVMS(build_vms(sc.spec.vms.urdf, sc.spec.vms.ee_frame, sc.spec.path))
    links = []
    for i, beam in enumerate(link_beams(rigid, sc.satellite, flexible), start=1):
        m = modes(beam, flexible.modes)
        links.append({"link": i, "length": beam.length, "tip_mass": beam.tip_mass, "tip_inertia": beam.tip_inertia,
                      "M": beam.M, "J": beam.J, "beta_l": m.beta_l.tolist(), "omega": m.omega.tolist(),
                      "frequency_hz": m.frequency_hz.tolist(), "modal_stiffness": m.stiffness().tolist(),
                      "tip_amplitude": m.tip_amplitude.tolist()})
    written = []
    if args.urdf is not None:
        _check_file(args.urdf, ".urdf", args.force)
        from .safeio import atomic_write

        written.append(str(atomic_write(args.urdf, sc.vms.built.urdf_text)))
    # the captured system linearised about the capture configuration: its elastic frequencies (the
    # pinv model is no tree: its satellite welded instead)
    capture = "weld" if sc.spec.simulation.capture == "pinv" else sc.spec.simulation.capture
    tree = sc.captured(capture).tree
    q0 = np.zeros(tree.nv)
    q0[: sc.vms.nv] = sc.p0
    arm = [n for n in rigid.coordinate_names[3:]]
    captured = {"capture": capture, "joints_free": elastic_frequencies(tree, q0).tolist(),
                "joints_held": elastic_frequencies(tree, q0, held=arm).tolist()}
    if args.json:
        print(json.dumps({"links": links, "modes": flexible.modes, "model": flexible.model,
                          "coordinates": list(sc.vms.coordinate_names), "elastic_coordinates": list(sc.vms.built.elastic),
                          "captured_frequencies": captured, "files": written}))
        return 0
    for path in written:
        print(f"wrote {path}")
    print(f"model {flexible.model}: coordinates {', '.join(sc.vms.coordinate_names)}")
    for key, label in (("joints_free", "joints free"), ("joints_held", f"{', '.join(arm)} held")):
        print(f"captured ({captured['capture']}), {label}: elastic frequencies "
              + ", ".join(f"{w:.6g}" for w in captured[key]) + " rad/s")
    for link in links:
        print(f"link {link['link']}: l = {link['length']:g} m, tip mass {link['tip_mass']:g} kg, tip inertia "
              f"{link['tip_inertia']:.6g} kg m^2 (M = {link['M']:.4g}, J = {link['J']:.4g})")
        for j, (x, w, f, a) in enumerate(zip(link["beta_l"], link["omega"], link["frequency_hz"], link["tip_amplitude"]), 1):
            print(f"  mode {j}: beta l = {x:.6f}, omega = {w:.6g} rad/s ({f:.6g} Hz), K = "
                  f"{link['modal_stiffness'][j - 1][j - 1]:.6g}, W(l) = {a:.6g}")
    return 0


def cmd_sweep(args) -> int:
    from . import sweep
    from .scenario import Scenario

    spec = sweep.load_sweep(args.spec)
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers = {args.workers}: expected an integer >= 1")
    if args.scheduler is not None and args.workers is not None:
        raise UserError("--workers and --scheduler exclude each other: the cluster has its own workers")
    base = planar_only(Scenario.load(spec.scenario), "sweep")
    if base.spec.control is None:
        raise UserError(f"{spec.scenario}: a sweep identifies the satellite after a controlled capture: add a [control] table")
    for i, case in enumerate(spec.cases[:1]):  # fail on a bad parameter before any worker starts
        sweep.case_scenario(base, case)
    workers = args.workers or os.cpu_count() or 1
    with progress_bar(len(spec.cases), args.quiet, "sweep") as bar:
        summary = sweep.run(spec, args.out, workers, args.scheduler, args.force, progress=bar.update)
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{summary['cases']} cases ({summary['resumed']} already done, {summary['ran']} run in "
              f"{summary['wall_s']:.1f} s, {summary['failed']} failed): wrote {summary['table']}")
    return 0


COMMANDS = {"impact": cmd_impact, "simulate": cmd_simulate, "identify": cmd_identify, "replay": cmd_replay,
            "reproduce": cmd_reproduce, "sweep": cmd_sweep, "modes": cmd_modes}


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    print(f"vmscap: warning: {message}", file=sys.stderr)


def main(argv=None) -> int:
    import warnings

    warnings.showwarning = _one_line_warning
    try:
        args = build_parser().parse_args(argv)
        return COMMANDS[args.command](args)
    except VmscapError as exc:
        print(f"vmscap: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("vmscap: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader left (e.g. `| head`): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except Exception as exc:  # an internal error: one line, or the traceback with VMSCAP_DEBUG=1
        if os.environ.get("VMSCAP_DEBUG"):
            raise
        print(f"vmscap: internal error: {type(exc).__name__}: {exc} (set VMSCAP_DEBUG=1 for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
