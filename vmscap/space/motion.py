"""3D motion after the capture: the VMS and the satellite as one Pinocchio tree, integrated on the
configuration manifold.

- weld: the satellite's inertia merged into the end-effector's link (`appendBodyToJoint`);
- hinge: a spherical joint at the grapple point carries the satellite (a ball contact: no moment).

Configurations hold unit quaternions (free-flyer, spherical joints), so q-dot is not v: the
integrator's state is (q, v) with q-dot = T(q) v, T mapping each joint's tangent velocity to its
coordinates' rates (the free-flyer's LOCAL linear velocity rotated into the world, a quaternion's
1/2 q (x) omega); the quaternions are normalised when sampled.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from ..engine import Multibody
from ..simulate import integrate, time_grid


def captured_tree3d(vms_model, sat, q_vms, capture: str) -> pin.Model:
    model = vms_model.model.copy()
    data = model.createData()
    pin.framesForwardKinematics(model, data, q_vms)
    ee = model.frames[vms_model.ee_frame]
    oMee = data.oMf[vms_model.ee_frame]
    oMsat = oMee * sat.model.frames[sat.grapple_frame].placement.inverse()
    if capture == "weld":
        joint = ee.parentJoint
        placement = data.oMi[joint].actInv(oMsat)
    elif capture == "hinge":
        joint = model.addJoint(ee.parentJoint, pin.JointModelSpherical(), ee.placement, "ball")
        placement = oMee.actInv(oMsat)
    else:
        raise ValueError(f"a 3D capture is weld or hinge, not {capture!r}")
    model.appendBodyToJoint(joint, sat.model.inertias[1], placement)
    model.addFrame(pin.Frame("satellite", joint, 0, placement, pin.FrameType.OP_FRAME))
    model.gravity = pin.Motion.Zero()
    return model


def configuration_rate(model: pin.Model, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """q-dot = T(q) v for free-flyer, spherical and one-degree-of-freedom joints."""
    out = np.empty(model.nq)
    for joint in model.joints[1:]:
        iq, iv, kind = joint.idx_q, joint.idx_v, joint.shortname()
        if kind == "JointModelFreeFlyer":
            quat = q[iq + 3: iq + 7]
            out[iq: iq + 3] = pin.Quaternion(quat[3], *quat[:3]).matrix() @ v[iv: iv + 3]
            out[iq + 3: iq + 7] = _quaternion_rate(quat, v[iv + 3: iv + 6])
        elif kind == "JointModelSpherical":
            out[iq: iq + 4] = _quaternion_rate(q[iq: iq + 4], v[iv: iv + 3])
        elif joint.nq == 1 and joint.nv == 1:
            out[iq] = v[iv]
        else:
            raise ValueError(f"no configuration rate for a {kind}")
    return out


def _quaternion_rate(quat, omega) -> np.ndarray:
    """d/dt of (x, y, z, w) under a body-frame angular velocity: 1/2 q (x) (omega, 0)."""
    xyz, w = quat[:3], quat[3]
    return 0.5 * np.concatenate([w * omega + np.cross(xyz, omega), [-xyz @ omega]])


def integrate3d(body: Multibody, q0, v0, times, rtol: float, atol: float, torque=None):
    """`simulate.integrate` with q-dot = T(q) v; (Q, V) at `times`, quaternions normalised."""
    model = body._model
    _, Q, V = integrate(body, q0, v0, times, rtol, atol, torque=torque,
                        rate=lambda q, v: configuration_rate(model, q, v))
    return np.array([pin.normalize(model, q) for q in Q]), V


def post_capture_state(tree: pin.Model, hit, capture: str, ee_frame_name: str) -> tuple[np.ndarray, np.ndarray]:
    """(q, v) of the captured tree just after the impact: the VMS's, and for the hinge the ball's
    identity quaternion and the satellite's angular velocity relative to the end-effector, in the
    end-effector's axes."""
    q, v = hit.vms_position.copy(), hit.vms_velocity.copy()
    if capture == "weld":
        return q, v
    data = tree.createData()
    q_full = np.concatenate([q, [0.0, 0.0, 0.0, 1.0]])
    v_full = np.concatenate([v, np.zeros(3)])
    pin.forwardKinematics(tree, data, q_full, v_full)
    frame = tree.getFrameId(ee_frame_name)
    pin.updateFramePlacements(tree, data)
    oMee = data.oMf[frame]
    omega_ee = pin.getFrameVelocity(tree, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).angular
    sat_pose = hit.satellite_position
    R_sat = pin.XYZQUATToSE3(sat_pose).rotation
    omega_sat = R_sat @ hit.satellite_velocity[3:]  # LOCAL -> world axes
    return q_full, np.concatenate([v, oMee.rotation.T @ (omega_sat - omega_ee)])


def arm_controller(tree: Multibody, n_arm: int, kp: float, damping_ratio: float, q_d: np.ndarray):
    """Computed torque (4.30) on the arm's joints, the free-flying base unactuated and eliminated
    (M~, C~ of 4.25 through M^-1 and ABA): forces on every coordinate of the tree."""
    from ..control import ComputedTorque, Gains, hold

    arm_v = tuple(range(6, 6 + n_arm))
    law = ComputedTorque(tree, arm_v, Gains.from_damping(kp, damping_ratio, n_arm), hold(q_d),
                         configuration=tuple(range(7, 7 + n_arm)))

    def torque(t, q, v):
        tau = np.zeros(tree.nv)
        tau[6:6 + n_arm] = law(t, q, v)
        return tau

    return torque


def simulate3d(sc, capture: str | None = None, duration: float = 10.0, output_step: float = 0.01,
               rtol: float = 1e-10, atol: float = 1e-12, control: dict | None = None, times=None):
    """Impact and the motion of the captured system: (t, Q, V, tree, hit). control = {"kp": ...,
    "damping_ratio": ..., "guess": pin.Inertia or None} holds the arm at its capture configuration,
    the base free, the controller's model holding the guessed satellite inertia (default: the true)."""
    capture = capture or sc.spec.capture
    hit = sc.impact(capture)
    nq = sc.system.nq_vms
    tree = Multibody(captured_tree3d(sc.vms_model, sc.satellite, sc.q0[:nq], capture))
    q0, v0 = post_capture_state(tree._model, hit, capture, sc.vms_model.model.frames[sc.vms_model.ee_frame].name)
    torque = None
    if control is not None:
        n_arm = sc.vms.nv - 6
        model = tree
        if control.get("guess") is not None:
            model = Multibody(captured_tree3d(sc.vms_model, sc.with_satellite(control["guess"]).satellite,
                                              sc.q0[:nq], capture))
        torque = arm_controller(model, n_arm, control.get("kp", 1.0), control.get("damping_ratio", 1.0),
                                sc.q0[7:7 + n_arm])
    t = time_grid(duration, output_step) if times is None else np.asarray(times, float)
    Q, V = integrate3d(tree, q0, v0, t, rtol, atol, torque)
    return t, Q, V, tree, hit


def guessed_inertia(sc, guess_mass: float | None) -> pin.Inertia | None:
    """The controller's satellite: the true shape (centre of mass, inertia per kg) at a guessed mass."""
    if guess_mass is None:
        return None
    true = sc.satellite.model.inertias[1]
    return pin.Inertia(guess_mass, true.lever, true.inertia * (guess_mass / true.mass))


def summary3d(sc, tree: Multibody, t, Q, V, hit) -> dict:
    """The `vmscap simulate --json` keys for a 3D run (configurations as x, y, z, qx, qy, qz, qw)."""
    nq, nv = sc.system.nq_vms, sc.system.nv_vms
    frame = tree.frame_id("satellite")

    def satellite(q, v):
        pos, rot = tree.frame_placement(frame, q)
        twist = tree.frame_velocity(frame, q, v)
        return pin.SE3ToXYZQUAT(pin.SE3(rot, pos)), twist

    pose, twist = satellite(Q[-1], V[-1])
    return {"t_final": float(t[-1]), "final_vms_position": Q[-1, :nq].tolist(), "final_vms_velocity": V[-1, :nv].tolist(),
            "final_satellite_position": pose.tolist(), "final_satellite_velocity": twist.tolist(),
            "kinetic_energy": {"initial": tree.kinetic_energy(Q[0], V[0]), "final": tree.kinetic_energy(Q[-1], V[-1])},
            "impact": hit.to_dict()}


def coordinate_columns(model: pin.Model) -> tuple[list[str], list[str]]:
    """CSV column names of a tree's configuration and velocity coordinates."""
    qnames, vnames = [], []
    for i in range(1, model.njoints):
        joint, name = model.joints[i], model.names[i]
        if joint.shortname() == "JointModelFreeFlyer":
            qnames += [f"{name}_{c}" for c in ("x", "y", "z", "qx", "qy", "qz", "qw")]
            vnames += [f"{name}_{c}" for c in ("vx", "vy", "vz", "wx", "wy", "wz")]
        elif joint.shortname() == "JointModelSpherical":
            qnames += [f"{name}_{c}" for c in ("qx", "qy", "qz", "qw")]
            vnames += [f"{name}_{c}" for c in ("wx", "wy", "wz")]
        else:
            qnames.append(name)
            vnames.append(f"{name}_dot")
    return qnames, vnames


def trajectory_csv(tree: Multibody, t, Q, V) -> str:
    """Header t, the tree's configuration coordinates, its velocity coordinates, energy, momenta."""
    qnames, vnames = coordinate_columns(tree._model)
    header = ["t", *qnames, *vnames, "kinetic_energy", *(f"linear_momentum_{c}" for c in "xyz"),
              *(f"angular_momentum_{c}" for c in "xyz")]
    rows = [",".join(header)]
    for ti, q, v in zip(t, Q, V):
        lin, ang = tree.momentum(q, v)
        values = [ti, *q, *v, tree.kinetic_energy(q, v), *lin, *ang]
        rows.append(",".join(f"{x:.17g}" for x in values))
    return "\n".join(rows) + "\n"


def replay_motion(sc, tree: Multibody, t, Q):
    """The run as a `replay.Motion` of the VMS and satellite side by side (the satellite's pose
    from the captured tree's satellite frame)."""
    from ..replay import Motion

    nq, frame = sc.system.nq_vms, tree.frame_id("satellite")
    poses = [pin.SE3ToXYZQUAT(pin.SE3(*reversed(tree.frame_placement(frame, q)))) for q in Q]
    return Motion(np.asarray(t), np.hstack([Q[:, :nq], np.array(poses)]), planar=False)


def read_trajectory_csv(path, sc):
    """A `vmscap simulate --out` CSV of a 3D scenario as a replay `Motion` (the capture model read
    off its columns: a hinge's ball joint has its own)."""
    from ..errors import UserError
    from ..safeio import read_input

    path = Path(path)
    lines = read_input(path, "CSV").splitlines()
    if not lines or not lines[0].startswith("t,"):
        raise UserError(f"{path}: expected the header of a `vmscap simulate --out` trajectory (t, ...)")
    header = lines[0].split(",")
    capture = "hinge" if "ball_qw" in header else "weld"
    nq = sc.system.nq_vms
    tree = Multibody(captured_tree3d(sc.vms_model, sc.satellite, sc.q0[:nq], capture))
    if header[1:1 + tree.nq] != coordinate_columns(tree._model)[0]:
        raise UserError(f"{path}: its columns are not this scenario's ({sc.spec.path.name}) configuration")
    try:
        data = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:] if ln.strip()])
    except ValueError:
        raise UserError(f"{path}: a value is not a number") from None
    if data.ndim != 2 or len(data) < 2 or not np.all(np.isfinite(data)):
        raise UserError(f"{path}: expected at least two rows of finite numbers")
    return replay_motion(sc, tree, data[:, 0], data[:, 1:1 + tree.nq])
