"""`detumble(scenario, ...)`: the capture, the stack, a law run in vmscap's integrator, the result.

Physics it respects (the issue's and Aghili 2009's): with the base unactuated no joint torque changes
the stack's angular momentum h_tot, so the target can only be rigidised (the arm's joint rates
stopped), after which the stack turns at I_sys(q)^-1 h_tot; stopping it needs base actuators
(wheels: their momentum is a state; thrusters: an external impulse).

After a hinge capture the satellite hangs on an unactuated joint at the grasp: no moment about its
axes passes, its force acts through the lever from the grasp to the satellite's centre of mass
(underactuated, like an acrobot). rigidise then stops the hinge's rate too; hold and qp stop the
arm only (target "arm": a per-step law does not stop the swing), optimal plans over the whole
underactuated stack, aghili applies the moment r x F the lever transmits (the plane only: a ball
hinge never transmits one along r). A hinge at the centre of mass turns nothing: refused.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ..config.actuation import ACTUATIONS, REQUIRED
from ..config.spec import MAX_DURATION, MAX_SAMPLES
from ..config.values import scalar_or_vector
from ..errors import UserError
from .laws import LAWS, Bounds, HoldLaw, QPLaw
from .result import Detumble, build_result
from .run import rates_within, run_law
from .stack import Stack

#: Defaults: the end tolerance on the target rates (rad/s; Vyas et al. 2022 end at 1e-3 rad/s), the
#: control step (s), how long the target must stay within tolerance (s).
TOLERANCE = 1e-3
CONTROL_STEP = 0.01
SETTLE = 0.5


#: The smallest torque, force or moment limit (N m, N): the QP's absolute tolerance (`laws`: eps_abs
#: 1e-9); a bound below it is below what the solver resolves (at 1e-320 N its 1/bound scaling
#: overflowed, and every QP of the run spun to its iteration cap on NaN).
MIN_LIMIT = 1e-9


def _limit(name: str, value) -> float:
    x = _positive(name, value)
    if x < MIN_LIMIT:
        raise UserError(f"{name} = {value!r}: expected a limit >= {MIN_LIMIT:g} (the QP solver's tolerance)")
    return x


def _positive(name: str, value) -> float:
    try:
        if isinstance(value, (bool, np.bool_)):  # True is no limit of 1 N m (the scenario files refuse it too)
            raise TypeError
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise UserError(f"{name} = {value!r}: expected a number > 0") from None
    if not np.isfinite(x) or x <= 0:
        raise UserError(f"{name} = {value!r}: expected a finite number > 0")
    return x


def joint_torque_limits(scenario, limit) -> np.ndarray:
    """One value (every arm joint) or one per joint; default the URDF's effort limits."""
    names = scenario.vms.arm_joints
    if limit is None:
        effort = scenario.vms.joint_limits().effort
        missing = [(n, e) for n, e in zip(names, effort) if not (np.isfinite(e) and e > 0)]
        if missing:
            # effort="0" is how many URDFs say "not stated": no torque at all would be no detumbling
            said = "states no effort limit" if not np.isfinite(missing[0][1]) else f"has effort {missing[0][1]:g}"
            raise UserError(f"joint {missing[0][0]!r} {said} in its URDF: give --joint-torque-limit "
                            "(one value, or one per joint)")
        return np.asarray(effort, float)
    values = np.atleast_1d(np.asarray(limit, dtype=object))
    out = np.array([_limit("--joint-torque-limit", x) for x in values])
    if len(out) == 1:
        return np.full(len(names), out[0])
    if len(out) != len(names):
        raise UserError(f"--joint-torque-limit: expected one value or {len(names)} (one per joint: "
                        f"{', '.join(names)}), got {len(out)}")
    return out


def _actuation(scenario, kind: str | None):
    spec = scenario.spec.actuation
    if kind is None or kind == spec.kind:
        return spec
    if kind not in ACTUATIONS:
        raise UserError(f"--actuation = {kind!r}: expected one of {', '.join(ACTUATIONS)}")
    missing = [k for k in REQUIRED[kind] if getattr(spec, k) is None]
    if missing:
        raise UserError(f"--actuation {kind}: the scenario's [base] table gives no {missing[0]} (actuation "
                        f"{kind!r} needs " + " and ".join(f"base.{k}" for k in REQUIRED[kind]) + ")")
    return replace(spec, kind=kind)


def detumble(scenario, law: str = "qp", *, actuation: str | None = None, joint_torque_limit=None,
             grasp_moment_limit=None, grasp_force_limit=None, tolerance: float = TOLERANCE,
             target: str | None = None, control_step: float = CONTROL_STEP, horizon: float | None = None,
             kp: float = 1.0, damping_ratio: float = 1.0, guess_mass: float | None = None,
             settle: float = SETTLE) -> Detumble:
    """Detumble the scenario's captured satellite (a weld or a hinge) with a law: `hold` (4.30),
    `qp`, `aghili`, or `optimal` (crocoddyl's minimum time, `vmscap.detumble.optimal`).

    target: "rigidise" (stop the relative rates: the arm's joints, and a hinge's; the default with an
    unactuated base) or "rest" (the base's rotation too; the default with wheels or thrusters). A
    hinge is unactuated: the arm turns the satellite only through the force at the grasp, offset
    from its centre of mass (underactuated, like an acrobot); `hold` then holds the arm only. horizon: the longest run (s;
    default 5 x the larger of the estimate and the bound, at least 60 s). guess_mass: the satellite's
    mass inside the law (kg; default the true one); the plant keeps the scenario's. settle: how long
    the target must stay within tolerance before the run ends (s; settle = horizon runs the whole
    horizon, as a timing of laws over equal runs needs)."""
    started = time.perf_counter()
    if law not in LAWS:
        raise UserError(f"--law = {law!r}: expected one of {', '.join(LAWS)}")
    sc = scenario
    kind = sc.spec.simulation.capture
    if kind not in ("weld", "hinge"):
        raise UserError(f"{sc.spec.path}: capture = {kind!r}: detumbling needs the satellite as a body of the stack's "
                        "tree: capture = \"weld\" or \"hinge\" (the thesis's pinv ties it by a pseudo-inverse, no body)")
    if sc.vms.built.elastic:
        raise UserError(f"{sc.spec.path}: detumbling takes rigid links: remove [flexible]")
    tolerance = _positive("--tolerance", tolerance)
    control_step = _positive("control step", control_step)
    settle = _positive("settle", settle)
    moment = None if grasp_moment_limit is None else _limit("--grasp-moment-limit", grasp_moment_limit)
    force = None if grasp_force_limit is None else _limit("--grasp-force-limit", grasp_force_limit)
    bounds = Bounds(joint_torque_limits(sc, joint_torque_limit), force, moment)
    spec = _actuation(sc, actuation)
    if target is None:
        target = "rigidise" if spec.kind == "none" else "rest"
    if target not in ("rigidise", "rest"):
        raise UserError(f"target = {target!r}: expected 'rigidise' or 'rest'")
    if target == "rest" and spec.kind == "none":
        raise UserError("--target rest: an unactuated base cannot stop the stack (no joint torque changes its angular "
                        "momentum): give [base] actuation = \"wheels\" or \"thrusters\", or rigidise")
    if law == "hold" and target == "rest":
        target = "rigidise"  # (4.30) drives the arm only: the base's actuators stay idle

    capture = sc.captured(kind)
    hit = sc.impact(kind)
    stack = Stack(capture, sc.vms, spec)
    if law != "hold":
        _check_hinge_lever(sc, stack)
    if law == "aghili" and stack.hinge_v.size > 1:
        raise UserError(f"{sc.spec.path}: --law aghili with a ball hinge (capture = \"hinge\" in space): the moment about "
                        "the satellite's centre is r x F, never along the lever r, so Aghili's moment -tau_b h/|h| is "
                        "not there to apply: use capture = \"weld\", or --law qp (the arm stopped, the satellite swinging)")
    q0, v0 = stack.initial_state(*capture.initial_state(hit))
    # rigidise: every relative rate, the arm's and a hinge's; rest: the base's rotation too, with
    # thrusters its translation as well (what their force is for). On a hinge, hold (4.30) and qp
    # stop the arm's joints only (target "arm"): the satellite swings on. A per-step law cannot stop
    # an unactuated hinge's swing (qp never reached 1e-3 rad/s in 60 s on Simulation 1's, Vyas's or
    # the space robot's hinge): that needs a plan over the horizon (optimal)
    if law in ("hold", "qp") and stack.hinge_v.size:
        if law == "qp" and target == "rest":
            raise UserError("--target rest with capture = \"hinge\": the qp law cannot stop the satellite's swing on "
                            "its unactuated hinge: use --law optimal, or rigidise (the arm's joints)")
        target = "arm"
    relative = np.concatenate([stack.arm_v, stack.hinge_v if target != "arm" else []]).astype(int)
    target_v = relative if target in ("rigidise", "arm") else np.concatenate(
        [relative, stack.base_angular, stack.base_linear if spec.kind == "thrusters" else []]).astype(int)

    # the joint-momentum estimate: H* = ((M^-1)_aa)^-1, the arm's free-floating inertia (4.25)
    Minv = stack.mass_matrix_inverse(q0)
    H_star = np.linalg.inv(Minv[np.ix_(stack.arm_v, stack.arm_v)])
    estimate = float(np.max(np.abs(H_star @ v0[stack.arm_v]) / bounds.joint_torque))
    h_s0 = stack.satellite_angular_momentum(q0, v0)
    stops_satellite = law == "aghili" or target == "rest"
    bound = float(np.linalg.norm(h_s0) / moment) if (moment is not None and stops_satellite) else None
    if spec.kind == "wheels" and target == "rest":
        h_G = stack.centroidal_angular_momentum(q0, v0)
        _check_capacity(stack, h_G, spec)
        bound = max(bound or 0.0, _wheel_bound(stack, h_G, spec))
    default = None
    if horizon is None:
        horizon = max(60.0, 5 * max(estimate, bound or 0.0))
        default = (f"at least 60 s, 5 x the joint-momentum estimate {estimate:.4g} s" if bound is None else
                   f"at least 60 s, 5 x the larger of the joint-momentum estimate {estimate:.4g} s and the bound "
                   f"{bound:.4g} s")
    horizon = _positive("horizon", horizon)
    _check_run_length(horizon, control_step, default)
    if bound is not None and horizon < bound:
        what = "|h_s| / tau_b" if moment is not None and stops_satellite else "the wheels' |h_G| / |tau_w|"
        raise UserError(f"infeasible: horizon {horizon:g} s is shorter than the bound on the time to rest "
                        f"({what} = {bound:.4g} s)")

    # the controller's own stack: the plant's, or one holding a guessed satellite mass (the
    # identified one, chapter 5): the law then acts on what it believes, the plant moves as it is
    model = stack
    if guess_mass is not None:
        guess = sc.with_satellite(inertia=sc.guessed(_positive("--guess-mass", guess_mass)))
        model = Stack(guess.captured(kind), guess.vms, spec)
    if law == "optimal":
        from .optimal_law import run_optimal

        return run_optimal(sc, stack, model, capture, q0, v0, bounds, spec, target, target_v, tolerance, horizon,
                           started, estimate, bound, control_step, settle)
    if law == "hold":  # (4.30)'s gains, checked as [control]'s are
        kp, damping_ratio = (_gain(sc, "kp", kp, positive=True), _gain(sc, "damping_ratio", damping_ratio, nonnegative=True))
    controller: HoldLaw | QPLaw = (HoldLaw(model, q0, kp, damping_ratio) if law == "hold"
                                   else QPLaw(model, bounds, control_step, target_v, law))
    if law == "aghili":
        sat = stack.satellite_frame

        def within(q, v):
            return float(np.abs(stack.frame_velocity(sat, q, v)[3:]).max()) <= tolerance
    else:
        within = rates_within(target_v, tolerance)

    sim = sc.spec.simulation
    samples = run_law(stack, controller, q0, v0, control_step, horizon, within, settle, sim.rtol, sim.atol,
                      thrusters=spec.kind == "thrusters")
    if samples.reached is None:
        from ..errors import NotConverged

        # what `within` measured: the satellite's spin for aghili, the target rates otherwise
        y = stack.satellite_angular_velocity(samples.Q[-1], samples.V[-1]) if law == "aghili" else samples.V[-1, target_v]
        raise NotConverged(f"law {law} did not bring the target within tolerance {tolerance:g} rad/s in the horizon "
                           f"{horizon:g} s: residual max |rate| = {np.abs(y).max():.3g} rad/s")
    return build_result(sc, stack, capture, law, spec, "satellite" if law == "aghili" else target, tolerance,
                        samples.reached, bound, estimate, samples, bounds, target_v, controller.solve_s,
                        time.perf_counter() - started, violations=getattr(controller, "violations", 0))


def _check_run_length(horizon: float, control_step: float, default: str | None) -> None:
    """A run of at most MAX_DURATION seconds and MAX_SAMPLES control steps (the simulation's own
    caps), each step within the horizon: a limit of 1e-300 N m made the default horizon 1e300 s, a
    loop without end. default: how the default horizon was reached (None: the caller's)."""
    what = f"horizon {horizon:.4g} s" if default is None else f"default horizon {horizon:.4g} s ({default})"
    if control_step > horizon:
        raise UserError(f"control step {control_step:g} s: longer than the {what}")
    if horizon > MAX_DURATION:
        remedy = "a shorter horizon" if default is None else "the limits are too small for this tumble"
        raise UserError(f"{what}: longer than the longest run, {MAX_DURATION:g} s: {remedy}")
    steps = horizon / control_step
    if steps > MAX_SAMPLES:
        raise UserError(f"control step {control_step:g} s: {steps:.4g} steps over the {what}; expected at most "
                        f"{MAX_SAMPLES}: a longer control step")


def _gain(sc, key: str, value, **checks):
    """kp or damping_ratio of the hold law: a number, or one per arm joint."""
    gain = scalar_or_vector(None, key, value, **checks)
    n = len(sc.vms.arm_joints)
    if isinstance(gain, tuple) and len(gain) != n:
        raise UserError(f"{key} = {list(gain)}: expected one value or {n} (one per arm joint)")
    return gain


def _check_hinge_lever(sc, stack) -> None:
    """A hinge at the satellite's centre of mass transmits a force through it and no moment about
    it: nothing the arm does turns the satellite, so its spin can be neither stopped nor matched to
    the stack's (only `hold`, which leaves it swinging, is meaningful)."""
    if not stack.hinge_v.size:
        return
    lever = float(np.linalg.norm(stack.hinge_offset()))
    size = float(np.sqrt(np.trace(stack.satellite_body.rotational) / stack.satellite_body.mass))
    if lever <= 1e-9 * size:
        raise UserError(f"{sc.spec.path}: capture = \"hinge\" at the satellite's centre of mass (lever {lever:.3g} m): "
                        "no force there turns it, so its spin cannot be stopped: use --law hold or capture = \"weld\"")


def _wheel_bound(stack, h_G, spec) -> float:
    """The wheels' lower bound on the time to rest: a wheel's axial momentum changes by its motor torque
    alone (a symmetric rotor), from zero at the capture (the rotors start still in inertial space), and
    at rest the wheels (on the base's axes) hold the whole angular momentum about the centre of mass,
    |h_w(T)| = |h_G|. With |h_w,i(T)| <= tau_i T on each axis, |h_G| <= T |tau|: T >= |h_G| / |tau|
    (in the plane |h_G,z| / tau_z)."""
    tau = np.asarray(spec.wheel_torque, float)
    if stack.planar:
        return float(abs(h_G[2]) / tau[-1])
    return float(np.linalg.norm(h_G) / np.linalg.norm(np.broadcast_to(tau, (3,))))


def _check_capacity(stack, h0, spec) -> None:
    """At rest the wheels hold the whole angular momentum about the centre of mass: more than they can
    is infeasible."""
    cap = np.asarray(spec.wheel_capacity)
    need = abs(h0[2]) if stack.planar else float(np.linalg.norm(h0))
    most = cap[0] if stack.planar else float(np.linalg.norm(cap))
    if need > most:
        raise UserError(f"infeasible: the stack's angular momentum {need:.4g} N m s exceeds what the wheels hold at "
                        f"rest ({most:.4g} N m s: base.wheel_capacity)")
