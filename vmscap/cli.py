"""The `vmscap` command: parse, call the Python API, print JSON or a summary, write files.

Thin on purpose: every option is checked by the same code that checks a scenario file's values
(`ScenarioSpec.with_simulation` / `with_control`), in the plane and in space alike. User errors
print one line on stderr and exit 2; "not identifiable" exits 3; internal errors 1.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from pathlib import Path

from .config import CAPTURE_MODELS, LIMIT_MODES
from .errors import UserError, VmscapError, one_line
from .paths import add_option, allowing
from .procs import stop_signals, wall_time
from .safeio import check_writable, output_set, shown

#: Option names of the overrides, for messages.
LABELS = {"capture": "--capture", "restitution": "--restitution", "duration": "--duration"}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as every other user error
        raise UserError(f"{self.prog}: {message}")


def _scenario_argument(sub: argparse.ArgumentParser, default: str = "the thesis's Simulation 1") -> None:
    sub.add_argument("scenario", nargs="?", default=None,
                     help=f"scenario TOML file, planar or 3D (default: {default}, shipped with vmscap)")


def _common(sub: argparse.ArgumentParser) -> None:
    _scenario_argument(sub)
    sub.add_argument("--capture", choices=CAPTURE_MODELS,
                     help="capture model (default: the scenario's; pinv, the thesis's map, is planar only)")
    sub.add_argument("--restitution", type=float, metavar="E", help="coefficient of restitution in [0, 1] (weld, hinge)")
    sub.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def build_parser() -> argparse.ArgumentParser:
    from . import __version__
    from .identify import METHODS

    parser = _Parser(prog="vmscap", description="Dynamics of a space robot capturing a tumbling satellite: the "
                     "impact, the motion after it, its control and the satellite's identification, planar "
                     "(the thesis's) or 3D.", epilog="`vmscap COMMAND --help` lists each command's options.")
    parser.add_argument("--version", action="version", version=f"vmscap {__version__}")
    subs = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")

    imp = subs.add_parser("impact", help="velocities, impulse, energy and momenta across the impact")
    _common(imp)

    sim = subs.add_parser("simulate", help="impact, then the post-capture motion")
    _common(sim)
    sim.add_argument("--duration", type=float, metavar="T", help="seconds after the impact (default: the scenario's)")
    sim.add_argument("--out", type=Path, metavar="DIR",
                     help="write trajectory.csv, its provenance trajectory.json and the figures (coordinates.png, or "
                          "damping.png with several damping ratios; satellite.png, energy_momentum.png, "
                          "end_effector.png; torques.png with a controller) into DIR")
    sim.add_argument("--format", choices=("csv", "parquet"),
                     help="the trajectory table's format (default: CSV, and Parquet beside it past 1e5 samples)")
    sim.add_argument("--force", action="store_true", help="overwrite existing files in --out and --replay")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.add_argument("--replay", type=Path, metavar="HTML",
                     help="write a self-contained HTML animation (meshcat) of the motion; opens with no server")
    ctl = sim.add_argument_group("control (eq. 4.30; default: the scenario's [control] table, if any)")
    ctl.add_argument("--no-control", action="store_true", help="free motion, even if the scenario has [control]")
    ctl.add_argument("--actuated", type=names, metavar="NAMES",
                     help="actuated joints, comma-separated, e.g. theta0,q1,q2 (default: the arm's joints)")
    ctl.add_argument("--kp", type=float, metavar="KP", help="proportional gain K_p (> 0)")
    ctl.add_argument("--damping-ratio", type=numbers, metavar="XI[,XI...]",
                     help="damping ratio xi >= 0, K_d = 2 xi sqrt(K_p); several values compare runs (Figs 4.5, 4.6)")
    ctl.add_argument("--guess-mass", type=float, metavar="M", help="satellite mass inside the controller, kg (> 0)")
    ctl.add_argument("--limits", choices=LIMIT_MODES,
                     help="the URDF's effort and velocity limits: ignore them (default), warn when the run exceeds "
                          "them, or saturate the torques at the effort")

    idf = subs.add_parser("identify", help="recover the satellite's mass, velocity (and in 3D inertia) from the joint motion",
                          description="Identify the satellite after the capture from the measured joint angles: "
                                      "simulated from the scenario (plant with its true satellite, controller with "
                                      "--guess-mass), or read from --data.")
    _scenario_argument(idf, "the thesis's Simulation 1 with control")
    idf.add_argument("--guess-mass", type=float, metavar="M",
                     help="satellite mass inside the controller that ran, kg (default: the scenario's control.guess_mass)")
    idf.add_argument("--method", default="nonlinear", choices=METHODS, help="identification method (default: nonlinear; "
                     "the others are the thesis's planar methods)")
    idf.add_argument("--parameters", choices=("mass", "inertia"),
                     help="what nonlinear fits besides the twist: the mass (the plane's default) or the 10 inertial "
                          "parameters (the default in 3D)")
    idf.add_argument("--capture", choices=CAPTURE_MODELS,
                     help="capture model of the data and of the fit (default: the scenario's)")
    idf.add_argument("--data", type=Path, metavar="FILE", help="measured joint angles, CSV with header t,q1,q2,... (t "
                     "from 0); a `vmscap simulate` trajectory.csv will do")
    idf.add_argument("--noise", type=float, default=0.0, metavar="SIGMA", help="white noise added to simulated data, rad")
    idf.add_argument("--seed", type=int, default=None, metavar="S", help="seed of the noise (an integer >= 0)")
    idf.add_argument("--channels", type=names, metavar="NAMES",
                     help="measured coordinates, e.g. q1,q2 (default: the actuated arm joints) or x_b,y_b,theta0,q1,q2 "
                          "(base pose channels too); with --data, the file's columns to use")
    idf.add_argument("--points", type=int, default=5, metavar="NP", help="N_p of coupled-discrete (default 5)")
    idf.add_argument("--initial-rates", choices=("data", "fit"), default="data",
                     help="linearised methods: read the rates at t = 0 off the data (the thesis) or fit them")
    idf.add_argument("--resolution", type=float, default=1e-5, metavar="RAD",
                     help="sensor resolution: motion below 6 x max(noise, resolution) is no information (default 1e-5)")
    idf.add_argument("--save-data", type=Path, metavar="FILE", help="write the simulated measurements as CSV")
    idf.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    idf.add_argument("--quiet", action="store_true", help="no progress bar")

    mds = subs.add_parser("modes", help="natural frequencies and mode shapes of the flexible links (§4.2)")
    mds.add_argument("scenario", help="planar scenario TOML with a [flexible] table")
    mds.add_argument("--modes", type=int, metavar="N", help="modes per link (default: the scenario's flexible.modes)")
    mds.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    mds.add_argument("--urdf", type=Path, metavar="FILE",
                     help="write the flexible VMS (the [flexible] table's model) as a plain URDF, springs included")
    mds.add_argument("--force", action="store_true", help="overwrite --urdf")

    from .plan.cli import add_parser as add_plan_parser

    add_plan_parser(subs, numbers, CAPTURE_MODELS)

    swp = subs.add_parser("sweep", help="many capture cases (a grid or a random sample): impact, response, identification",
                          description="Run a sweep file's cases, each an impact, the controlled response and an "
                                      "identification, into DIR/sweep.csv. Run again on the same DIR, a sweep that "
                                      "was stopped or killed resumes where it was.")
    swp.add_argument("spec", type=Path, help="sweep TOML file (see models/sweeps/)")
    swp.add_argument("--out", type=Path, required=True, metavar="DIR",
                     help="folder of the results (resumed if it holds this sweep)")
    swp.add_argument("--workers", type=int, default=None, metavar="N", help="local worker processes (default: the CPU count)")
    swp.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask cluster, e.g. tcp://10.0.0.5:8786")
    swp.add_argument("--force", action="store_true", help="start again, discarding the cases DIR holds")
    swp.add_argument("--quiet", action="store_true", help="no progress bar")
    swp.add_argument("--json", action="store_true", help="print a JSON summary on stdout")

    rpl = subs.add_parser("replay", help="animate a trajectory CSV in the browser (meshcat)")
    rpl.add_argument("trajectory", type=Path, help="trajectory.csv (or .parquet) written by `vmscap simulate --out`")
    _scenario_argument(rpl)
    rpl.add_argument("--out", type=Path, metavar="HTML", help="write a self-contained HTML file")
    rpl.add_argument("--serve", action="store_true",
                     help="play it on a live meshcat server bound to 127.0.0.1; prints the URL; Ctrl-C stops it")
    rpl.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    rpl.add_argument("--json", action="store_true", help="print one JSON object on stdout")

    rep = subs.add_parser("reproduce", help="the thesis's Tables 6.1 and 6.2 and figures, computed again, beside its values")
    rep.add_argument("--out", type=Path, required=True, metavar="DIR",
                     help="write index.md, the tables (tables.md, table_6_1.csv, table_6_2.csv) and the figures (PNG)")
    rep.add_argument("--no-figures", action="store_true", help="the tables only")
    rep.add_argument("--force", action="store_true", help="overwrite existing files in --out")
    rep.add_argument("--quiet", action="store_true", help="no progress bar")
    rep.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    rob = subs.add_parser("robots", help="the robot-data arms vmscap has checked: DoF, joints, end-effector, status")
    rob.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    from .detumble.cli import add_parser as add_detumble

    add_detumble(subs, numbers, _scenario_argument)
    for command in subs.choices.values():
        add_option(command)
    return parser


def numbers(text: str) -> list[float]:
    """A comma-separated list of numbers."""
    try:
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got {text!r}") from None


def names(text: str) -> list[str]:
    """A comma-separated list of names."""
    return [x.strip() for x in text.split(",") if x.strip()]


# --- shared steps ---------------------------------------------------------------------------------


def _load(args, default: str = "thesis_sim1.toml"):
    """The scenario with the command line's simulation overrides, checked as the file's values."""
    from .paths import shipped_scenario
    from .scenario import Scenario

    sc = Scenario.load(args.scenario or shipped_scenario(default))
    changes = {k: getattr(args, k, None) for k in LABELS}
    return sc.with_simulation(LABELS, **changes)


def _default_note(args, sc) -> None:
    """Without a scenario the commands run the thesis's Simulation 1: say so, and how to get the
    thesis's own numbers, on stderr (stdout is the result, which a user may pipe)."""
    if args.scenario is None and not args.json:
        _say(f"scenario: the thesis's Simulation 1 ({sc.spec.path.name}, shipped with vmscap), "
             f"{sc.spec.simulation.capture} capture; `--capture pinv` gives the thesis's own numbers (§4.1.1)")


def print_json(result: dict) -> None:
    """One JSON object on stdout; a non-finite number is an error, never `NaN` in a file that other
    programs read as JSON."""
    from .results import non_finite

    where = non_finite(result)
    if where:
        raise UserError(f"the result's {where} is not finite: the inputs drive the model out of floating point "
                        "(check the masses, inertias and velocities for extreme values)")
    print(json.dumps(result, allow_nan=False))


def _check_outputs(out: Path | None, files, force: bool) -> None:
    if out is None:
        return
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    folders = [n for n in files if (out / n).is_dir()]
    if folders:  # --force overwrites files, never a folder: refused before the work, nothing written
        raise UserError(f"--out {out}: {folders[0]} is a folder; remove it or use another --out")
    clash = [n for n in files if (out / n).exists()]
    if clash and not force:
        raise UserError(f"--out {out}: {clash[0]} exists; use --force to overwrite")
    check_writable(out, "--out", folder=True)


def _check_file(path: Path | None, suffix: str, force: bool) -> None:
    if path is None:
        return
    if path.suffix.lower() != suffix:
        raise UserError(f"{path}: expected a {suffix} file name")
    if path.is_dir():  # --force overwrites a file, never a folder: refused before the work, as --out's
        raise UserError(f"{path}: is a folder; expected a {suffix} file name")
    if path.exists() and not force:
        raise UserError(f"{path}: exists; use --force to overwrite")
    check_writable(path)


def _vec(x) -> str:
    return "[" + ", ".join(f"{v: .6g}" for v in x) + "]"


def progress_bar(total: float | None, quiet: bool, desc: str):
    """A tqdm bar on a terminal's stderr; nothing when --quiet or not on a terminal. A total of None:
    a counter of runs, for work whose length is not known beforehand."""
    from tqdm import tqdm

    shape = "{l_bar}{bar}| {n:.4g}/{total:.4g} [{elapsed}<{remaining}]" if total is not None else \
        "{desc}: {n} model runs [{elapsed}, {rate_fmt}{postfix}]"
    return tqdm(total=total, desc=desc, disable=quiet or not sys.stderr.isatty(), file=sys.stderr, leave=False,
                bar_format=shape, unit="run")


def _print_impact(hit, sc) -> None:
    print(f"capture model        {hit.capture} (restitution {hit.restitution:g})")
    print(f"VMS velocity after   {_vec(hit.vms_velocity)}   ({', '.join(sc.velocity_names)}; the base's world-axis twist)")
    print(f"satellite vel. after {_vec(hit.satellite_velocity)}   ({', '.join(sc.satellite_velocity_names)}; world axes)")
    print(f"impulse on the VMS   {_vec(hit.impulse)}")
    ke = hit.kinetic_energy
    print(f"kinetic energy       {ke.before:.6g} J -> {ke.after:.6g} J (loss {hit.energy_loss:.6g} J)")
    print(f"linear momentum      {_vec(hit.linear_momentum.before)} -> {_vec(hit.linear_momentum.after)} N s")
    print(f"angular momentum     {_vec(hit.angular_momentum.before)} -> {_vec(hit.angular_momentum.after)} N m s")


# --- the commands ---------------------------------------------------------------------------------


def cmd_impact(args) -> int:
    sc = _load(args)
    hit = sc.impact()
    if args.json:
        print_json(hit.to_dict())
    else:
        _default_note(args, sc)
        _print_impact(hit, sc)
    return 0


def _title(sc, traj) -> str:
    name = sc.spec.path.name if sc.spec.path is not None else "scenario"
    return f"{name}: {traj.capture} capture, {traj.t[-1]:g} s" + (", controlled" if traj.torques is not None else "")


def _control_summary(sc, traj) -> dict:
    """The controller's settings, as `simulate --json` and the trajectory's sidecar give them."""
    c = sc.spec.control
    return {"actuated": list(traj.actuated), "kp": c.kp, "damping_ratio": c.damping_ratio,
            "guess_mass": c.guess_mass if c.guess_mass is not None else sc.satellite.mass,
            "model": c.model or traj.capture, "limits": c.limits}


def cmd_simulate(args) -> int:
    from . import figures, provenance, tables
    from .simulate import time_grid

    ratios = args.damping_ratio or [None]
    several = len(ratios) > 1
    changes = {"actuated": args.actuated, "kp": args.kp, "guess_mass": args.guess_mass,
               "damping_ratio": ratios[0], "limits": args.limits}
    if args.no_control and any(v is not None for v in changes.values()):
        raise UserError("--no-control cannot be combined with --actuated, --kp, --damping-ratio, --guess-mass or "
                        "--limits")
    sc = _load(args)
    if not args.no_control:
        sc = sc.with_control(**changes)
    controlled = not args.no_control and sc.spec.control is not None
    if several and not controlled:
        raise UserError("--damping-ratio with several values needs a controller: add [control] or --actuated")
    tags = [f"_xi{xi:g}" if several else "" for xi in ratios]
    samples = len(time_grid(sc.spec.simulation.duration, sc.spec.simulation.output_step))
    # a long run is also a Parquet table: a CSV of 1e5 rows and more is slow to read
    formats = [args.format] if args.format else ["csv", "parquet"] if samples > tables.PARQUET_ROWS else ["csv"]
    stems = [f"trajectory{tag}" for tag in tags]
    sidecars = [f"{stem}.json" for stem in stems]
    table_files = [f"{stem}.{kind}" for stem in stems for kind in formats]
    elastic = bool(sc.vms.built.elastic)
    plots = ["damping.png" if several else "coordinates.png", *figures.SIMULATION_FIGURES] + \
        (["torques.png"] if controlled else []) + (["deflection.png"] if elastic else [])
    # the grasp's wrench needs a satellite body in a rigid tree (not the pinv map, not flexible links)
    plots += [] if sc.spec.simulation.capture == "pinv" or elastic else ["grasp.png"]
    _check_outputs(args.out, table_files + sidecars + plots, args.force)
    _check_file(args.replay, ".html", args.force)
    runs = []
    duration = sc.spec.simulation.duration
    with progress_bar(round(duration * len(ratios), 6), args.quiet, "simulate") as bar:
        for k, xi in enumerate(ratios):
            case = sc.with_control(damping_ratio=xi) if controlled else sc
            advance = lambda t, k=k: bar.update(max(0.0, k * duration + t - bar.n))  # noqa: E731
            runs.append(case.simulate(control=None if controlled else False, progress=advance))
    first = runs[0]
    written = []
    with output_set() as files:  # the CSVs, the figures and the replay appear together or not at all
        if args.out is not None:
            labels = [rf"$\xi$ = {xi:g}" for xi in ratios] if several else None
            title = "Damping-ratio comparison (Figs 4.5, 4.6)" if several else "Displacement from the capture configuration"
            for xi, traj, stem, sidecar in zip(ratios, runs, stems, sidecars):
                for kind in formats:
                    (traj.to_csv if kind == "csv" else traj.to_parquet)(files.path(args.out / f"{stem}.{kind}"))
                control = _control_summary(sc.with_control(damping_ratio=xi), traj) if controlled else None
                provenance.write_sidecar(files.path(args.out / sidecar), traj, traj.columns()[0], control,
                                         table=args.out / f"{stem}.{formats[0]}")
            figures.plot_coordinates(runs, files.path(args.out / plots[0]), labels, title=title)
            figures.write_simulation_figures(runs, lambda name: files.path(args.out / name), labels)
            if controlled:
                figures.plot_torques(runs, files.path(args.out / "torques.png"), labels)
            if elastic:
                figures.plot_tip_deflections(runs, files.path(args.out / "deflection.png"), labels,
                                             sc.vms.arm_joints, sc.spec.vms.ee_frame)
            if "grasp.png" in plots:
                figures.plot_grasp(runs, files.path(args.out / "grasp.png"), labels)
            written += [str(args.out / name) for name in table_files + sidecars + plots]
        if args.replay is not None:
            first.replay(files.path(args.replay), title=_title(sc, first))
            written.append(str(args.replay))
    result = {"capture": first.capture, **first.to_dict(), "elastic_coordinates": list(sc.vms.built.elastic),
              "impact": first.impact.to_dict()}
    if controlled:
        result["control"] = _control_summary(sc, first)
    if several:
        result["runs"] = [{"damping_ratio": xi, **t.to_dict()} for xi, t in zip(ratios, runs)]
    result["files"] = written
    if args.json:
        print_json(result)
        return 0
    _default_note(args, sc)
    _print_impact(first.impact, sc)
    for xi, traj in zip(ratios, runs):
        head = f"xi = {xi:g}: " if several else ""
        print(f"{head}after {traj.t[-1]:g} s   q = {_vec(traj.p[-1])}")
        for name, (dev, t) in traj.peaks().items():
            print(f"    {name:8s} peak deviation {dev: .6g} at t = {t:.4g} s")
        peak = traj.peak_grasp()
        if peak is not None:
            print(f"    grasp    peak force {peak[0]:.6g} N, peak moment {peak[1]:.6g} N m (about the satellite's centre)")
        for name, spans in (traj.saturation or {}).items():
            if spans:
                print(f"    {name:8s} saturated " + ", ".join(f"[{a:.4g}, {b:.4g}] s" for a, b in spans))
    for path in written:
        print(f"wrote {path}")
    return 0


def cmd_identify(args) -> int:
    from .config import as_count, as_float
    from .identify import identify, read_csv, simulate_measurements
    from .identify.data import check_guess

    as_float(None, "--noise", args.noise, nonnegative=True)
    as_float(None, "--resolution", args.resolution, positive=True)
    as_count(None, "--points", args.points, 1, 1000)
    if args.seed is not None:
        as_count(None, "--seed", args.seed, 0, 2**63 - 1)
    if args.data is not None and (args.noise or args.seed is not None):
        raise UserError("--noise and --seed shape simulated data; they cannot go with --data")
    if args.save_data is not None and (args.data is not None):
        raise UserError("--save-data writes simulated measurements; it cannot go with --data")
    _check_file(args.save_data, ".csv", False)
    sc = _load(args, "thesis_sim1_control.toml")
    control = sc.spec.control
    if control is None:
        raise UserError(f"{sc.spec.path}: identification needs the controller that ran: add a [control] table")
    guess = args.guess_mass if args.guess_mass is not None else control.guess_mass
    if guess is None:
        raise UserError(f"{sc.spec.path}: give --guess-mass (the satellite mass inside the controller), or control.guess_mass")
    guess = check_guess(guess)
    with output_set() as files:  # --save-data appears with a result, not before a failure
        if args.data is not None:
            meas = read_csv(args.data, sc, args.channels)
        else:
            meas = simulate_measurements(sc, guess, channels=args.channels, noise=args.noise, seed=args.seed)
            if args.save_data is not None:
                meas.to_csv(files.path(args.save_data))
        # the fit's length is not known beforehand: the bar counts the model's runs, naming the start
        with progress_bar(None, args.quiet or args.json, "identify") as bar:
            def heard(start: str, runs: int) -> None:
                bar.set_postfix_str(start, refresh=False)
                bar.update(runs)

            est = identify(sc, meas, guess, args.method, points=args.points, initial_rates=args.initial_rates,
                           resolution=args.resolution, parameters=args.parameters, progress=heard)
    result = est.to_dict()
    result["guess_mass"] = guess
    result["data"] = meas.source
    if meas.truth is not None:
        result["truth"] = meas.truth
        result["mass_error"] = (est.mass - meas.truth["mass"]) / meas.truth["mass"]
    if args.json:
        print_json(result)
        return 0
    std = "" if est.mass_std is None else f" +- {est.mass_std:.4g}"
    print(f"method      {est.method} ({est.details.get('capture', sc.spec.simulation.capture)} capture, guess {guess:g} kg)")
    truth = "" if meas.truth is None else \
        f"   (true {meas.truth['mass']:g} kg, error {100 * result['mass_error']:+.4f} %)"
    weak = " (marginal)" if "mass" in est.marginal else ""
    print(f"mass        {est.mass:.6g}{std} kg{weak}{truth}")
    if est.inertia is not None:
        print(f"centre      {_vec(est.inertia.com)} m")
        print(f"inertia     {_vec(est.inertia.rotational.ravel())} kg m^2 (row by row, about the centre)")
    for name, value, s_ in zip(est.velocity.observable, est.velocity.values, est.velocity.std):
        text = "not observable" if value is None else f"{value: .6g}" + ("" if s_ is None else f" +- {s_:.3g}")
        text += " (marginal)" if name in est.marginal else ""
        print(f"{name:11s} {text}")
    if est.inertial_parameters is not None:
        hidden = [k for k, (v, _) in est.inertial_parameters.items() if v is None]
        if hidden:
            print(f"not identifiable: {', '.join(hidden)}")
    if est.marginal:
        print(f"marginal    {', '.join(est.marginal)}: barely determined by the data (a direction of the "
              "sensitivities near the rank tolerance); a number, but no firm verdict")
    if est.velocity.note:
        print(f"note        {est.velocity.note}")
    print(f"wall time   {est.wall_s * 1000:.1f} ms")
    return 0


def _replayed(args):
    """The scenario and the trajectory of `replay`: the scenario named, else the one the table's
    sidecar names, else the default; a table that is not the default's says what to pass."""
    from . import provenance
    from .trajectory import needed_columns, read_csv, read_header

    defaulted = args.scenario is None
    if defaulted:
        found = provenance.scenario_of(args.trajectory)
        if found is not None:
            args.scenario, defaulted = str(found), False
    sc = _load(args)
    if defaulted:
        missing = [n for n in needed_columns(sc) if n not in read_header(args.trajectory)]
        if missing:
            raise UserError(f"{args.trajectory}: no scenario given, no {provenance.sidecar_path(args.trajectory).name} "
                            f"beside it, and it is not the default scenario's ({sc.spec.path.name}: no column "
                            f"{missing[0]!r}): pass the scenario that wrote it: vmscap replay {args.trajectory} "
                            "SCENARIO.toml")
    return sc, read_csv(args.trajectory, sc)


def cmd_replay(args) -> int:
    if args.out is None and not args.serve:
        raise UserError("replay: give --out FILE.html or --serve")
    if args.out is not None and args.serve:
        raise UserError("replay: --out and --serve exclude each other")
    _check_file(args.out, ".html", args.force)
    sc, traj = _replayed(args)
    if args.serve:
        from .replay import serve

        def ready(url):
            print(f"serving {url} (127.0.0.1 only); Ctrl-C stops", flush=True)

        serve(traj, sc.system, on_ready=ready)
        with contextlib.suppress(OSError):  # after a hang-up there is no terminal to tell
            print("stopped", flush=True)
        return 0
    from .replay import MAX_FRAMES, write_html

    path = write_html(traj, sc.system, args.out, title=f"{args.trajectory.name} ({sc.spec.path.name})")
    if args.json:
        print_json({"files": [str(path)], "frames": min(len(traj.t), MAX_FRAMES), "t_final": float(traj.t[-1])})
    else:
        print(f"wrote {path}")
    return 0


def cmd_reproduce(args) -> int:
    from . import reproduce

    _check_outputs(args.out, (*reproduce.TABLE_FILES, "index.md"), args.force)
    ticks = 2 * len(reproduce.GUESSES) + (0 if args.no_figures else reproduce.FIGURE_TICKS)
    with output_set() as files, progress_bar(ticks, args.quiet, "reproduce") as bar:
        stage = files.folder(args.out)  # tables, figures and index appear together or not at all
        rows = reproduce.mass_tables(progress=lambda: bar.update(1))
        names = [p.name for p in reproduce.write(stage, rows)]
        index = [] if args.no_figures else reproduce.figures(stage, progress=lambda: bar.update(1))
        names += [name for _, name, _ in index]
        (stage / "index.md").write_text(reproduce.index_markdown(index))
        names.append("index.md")
    written = [str(args.out / n) for n in names]
    worst = max(abs(r.deviation) for r in rows)
    worst_nl = max(abs(r.nonlinear_error) for r in rows)
    if args.json:
        print_json({"rows": [r.to_dict() for r in rows], "max_deviation": worst, "max_nonlinear_error": worst_nl,
                    "files": written})
    else:
        print(reproduce.to_markdown(rows))
        print(f"largest deviation from the thesis's discrete column: {100 * worst:.3f} %; "
              f"largest nonlinear error: {100 * worst_nl:.1e} %")
        for path in written:
            print(f"wrote {path}")
    return 0


def cmd_modes(args) -> int:
    from dataclasses import replace

    import numpy as np

    from .config import parse_flexible
    from .elastic import elastic_frequencies
    from .engine import VMS
    from .kinematics import PLANE
    from .model import build_vms
    from .modes import link_beams, modes
    from .safeio import atomic_write
    from .scenario import Scenario

    sc = Scenario.load(args.scenario)
    if not sc.kinematics.planar:
        raise UserError(f"{args.scenario}: a 3D scenario: flexible links are planar only (the thesis's §4.2 beams)")
    if sc.spec.flexible is None:
        raise UserError(f"{args.scenario}: no [flexible] table: give the links' flexural_rigidity and linear_density")
    flexible = sc.spec.flexible
    if args.modes is not None:  # the same model as flexible.modes = N in the file
        overrides = {**flexible.__dict__, "modes": args.modes}
        flexible = parse_flexible(overrides, sc.spec.path, {"modes": "--modes"})
        sc = Scenario.from_spec(replace(sc.spec, flexible=flexible))
    rigid = VMS(build_vms(sc.spec.vms, PLANE, sc.spec.path), PLANE)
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
        written.append(str(atomic_write(args.urdf, sc.vms.built.urdf_text or "")))
    # the captured system linearised about the capture configuration: its elastic frequencies (the
    # pinv model is no tree: its satellite welded instead)
    capture = "weld" if sc.spec.simulation.capture == "pinv" else sc.spec.simulation.capture
    tree = sc.captured(capture).tree  # type: ignore[attr-defined]  # weld, hinge: a TreeCapture
    q0 = np.zeros(tree.nv)
    q0[: sc.vms.nv] = sc.p0
    arm = list(rigid.arm_joints)
    captured = {"capture": capture, "joints_free": elastic_frequencies(tree, q0).tolist(),
                "joints_held": elastic_frequencies(tree, q0, held=arm).tolist()}
    if args.json:
        print_json({"links": links, "modes": flexible.modes, "model": flexible.model,
                    "coordinates": list(sc.vms.coordinate_names), "elastic_coordinates": list(sc.vms.built.elastic),
                    "captured_frequencies": captured, "files": written})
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

    spec = sweep.load_sweep(args.spec)
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers = {args.workers}: expected an integer >= 1")
    if args.scheduler is not None and args.workers is not None:
        raise UserError("--workers and --scheduler exclude each other: the cluster has its own workers")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    workers = args.workers or cores
    if workers > cores:  # more processes than cores only share them, at a worker's memory each
        import warnings

        warnings.warn(f"--workers {workers}: more than the {cores} cores here; using {cores}", stacklevel=1)
        workers = cores
    workers = min(workers, spec.count)
    with progress_bar(spec.count, args.quiet, "sweep") as bar:
        summary = sweep.run(spec, args.out, workers, args.scheduler, args.force, progress=bar.update)
    for text, cases, variants in _warning_kinds(summary["warnings"]):  # the workers' warnings, once per kind
        listed = ", ".join(map(str, cases[:8])) + (f" and {len(cases) - 8} more" if len(cases) > 8 else "")
        alike = f" (and {variants - 1} more like it with other numbers)" if variants > 1 else ""
        _say(f"vmscap: warning: {len(cases)} case(s) ({listed}): {text}{alike}")
    if args.json:
        print_json(summary)
    else:
        print(f"{summary['cases']} cases ({summary['resumed']} already done, {summary['ran']} run in "
              f"{summary['wall_s']:.1f} s, {summary['failed']} failed): wrote {summary['table']}")
        for cause, count in summary["failures"].items():
            print(f"    failed: {count} x {cause}")
        if summary["poor_fits"]:
            print(f"    ok but a poor fit (PoorFitWarning: its standard deviations do not hold): {summary['poor_fits']}")
        for path in summary["files"][1:]:
            print(f"wrote {path}")
    return 0


def cmd_plan(args) -> int:
    from .plan.cli import run

    return run(args, lambda a: _load(a, "space_robot_capture.toml"), print_json, _check_outputs, _check_file, output_set)


def cmd_robots(args) -> int:
    from .model.registry import REGISTRY

    if args.json:
        print_json({"robots": [entry.to_dict() for entry in REGISTRY]})
        return 0
    rows = [("robot", "DoF", "joints", "ee_frame", "status")]
    rows += [(e.name, str(e.dof) if e.joints else "-", e.joint_types or "-", e.ee_frame or "-", e.status)
             for e in REGISTRY]
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    for row in rows:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths)) + "  " + row[4])
    return 0


def cmd_detumble(args) -> int:
    from .detumble.cli import run

    return run(args, _load, _check_outputs, _check_file, print_json, output_set)


COMMANDS = {"detumble": cmd_detumble, "impact": cmd_impact, "simulate": cmd_simulate, "identify": cmd_identify,
            "replay": cmd_replay, "reproduce": cmd_reproduce, "sweep": cmd_sweep, "modes": cmd_modes, "robots": cmd_robots,
            "plan": cmd_plan}


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    _say(f"vmscap: warning: {message}")


def _say(text: str) -> None:
    with contextlib.suppress(OSError):  # no terminal left to tell (a hang-up), or a full one
        print(one_line(text), file=sys.stderr)


def _warning_kinds(heard: dict) -> list[tuple[str, list[int], int]]:
    """Warnings text -> cases, grouped by kind (the text with its numbers left out): per kind the
    first text, every case that raised one, and how many texts it gathers."""
    import re

    kinds: dict[str, list] = {}
    for text, cases in heard.items():
        kinds.setdefault(re.sub(r"\d+(\.\d*)?([eE][-+]?\d+)?", "#", text), []).append((text, cases))
    return [(group[0][0], sorted(c for _, cs in group for c in cs), len(group)) for group in kinds.values()]


#: Wall time one command may take (s), checked where the work is (integrations, fits): a capture
#: takes seconds, the thesis's tables minutes; an hour is more than a session gives.
COMMAND_WALL_S = 3600.0


def main(argv=None) -> int:
    """Every message is one line (`errors.one_line`: a newline in a key, a path or a value is
    shown as \\n); SIGTERM and SIGHUP stop a command as Ctrl-C does (`procs.stop_signals`)."""
    import warnings

    warnings.showwarning = _one_line_warning
    try:
        with stop_signals():
            parser = build_parser()
            args = parser.parse_args(argv)
            if args.command is None:  # `vmscap` alone: what it does and how to start
                parser.print_help()
                return 0
            # a sweep is exempt: it runs as long as its cases, journaled and resumable, each case's
            # fit under its own cap
            cap = (contextlib.nullcontext() if args.command == "sweep" else
                   wall_time(COMMAND_WALL_S, f"vmscap {args.command}", "ask for less: a shorter duration or record, "
                             "a coarser output_step, fewer modes or segments"))
            with allowing(getattr(args, "allow_path", None)), cap:
                return COMMANDS[args.command](args)
    except VmscapError as exc:
        _say(f"vmscap: error: {exc}")
        return exc.exit_code
    except KeyboardInterrupt as exc:
        _say("vmscap: interrupted")
        return getattr(exc, "exit_code", 130)
    except BrokenPipeError:  # the reader left (e.g. `| head`): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:
        if exc.filename is None or os.environ.get("VMSCAP_DEBUG"):
            return _internal(exc)
        # a file the user named (vmscap opens no other): unwritable, on a full or read-only device
        _say(f"vmscap: error: {shown(exc.filename)}: {exc.strerror or type(exc).__name__}")
        return 2
    except Exception as exc:  # noqa: BLE001
        return _internal(exc)


def _internal(exc: BaseException) -> int:
    """An internal error: one line, or the traceback with VMSCAP_DEBUG=1."""
    if os.environ.get("VMSCAP_DEBUG"):
        raise exc
    _say(f"vmscap: internal error: {type(exc).__name__}: {exc} (set VMSCAP_DEBUG=1 for the traceback)")
    return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
