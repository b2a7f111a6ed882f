"""The post-capture stack as one Pinocchio tree, with the base's actuators: an engine-level module.

Like `vmscap.engine`, this module holds a Pinocchio Model and its Data (and nothing else in
`vmscap.detumble` does): the post-capture tree of `capture.TreeCapture` (weld: the satellite's inertia
merged into the end-effector's link; hinge: the satellite on an unactuated joint at the grasp, revolute
z in the plane or a ball in space, whose transmitted force RNEA reads) plus, for `[base] actuation =
"wheels"`, one revolute joint per reaction wheel on the base's joint (about z in the plane; the base's
x, y, z in space), its rotor a massless disk of axial inertia J. The wheels' rates are then states of
the tree, so Pinocchio's momentum of the stack is body + wheels, and a wheel's motor torque is an
internal one.

What the laws and the minimum-time planner take of it, as numpy: M, ABA, the satellite body's
Newton-Euler wrench map (`Multibody.body_wrench_map`), its angular momentum about its centre of
mass, the wheels' momenta, and the box on the generalized force per velocity coordinate (lower,
upper): zero-width for what no actuator drives; the thrusters' limits on the base's coordinates
(the plane's world-axis x_b, y_b, theta0; a free-flyer's body-axis force and moment, Pinocchio's
generalized force of that joint); joint and wheel torques on their joints.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..config.actuation import ActuationSpec
from ..engine import LWA, VMS, BodyWrench, Multibody, cross3

WHEEL_JOINTS = {"x": pin.JointModelRX, "y": pin.JointModelRY, "z": pin.JointModelRZ}


def base_joint(model: pin.Model, base_v: slice) -> int:
    """The joint that carries the spacecraft's body: the last of the base's coordinates."""
    return next(j for j in range(1, model.njoints)
                if model.joints[j].idx_v + model.joints[j].nv == base_v.stop)


class Stack(Multibody):
    """The captured stack (weld or hinge) with its base's actuators, in coordinates (tree's q, wheels'
    angles). A hinge capture's joint at the grasp (`hinge_v`: the plane's phi, a ball's three) is
    unactuated: its box is [0, 0], no moment about it passes."""

    def __init__(self, capture, vms: VMS, actuation: ActuationSpec):
        model = capture.tree.pinocchio_model.copy()
        self.planar = vms.kinematics.planar
        self.base_v = vms.base_v
        self.base_joint = base_joint(model, vms.base_v)
        self.actuation = actuation
        self.tree_nq, self.tree_nv = capture.nq, capture.nv
        axes = ("z",) if self.planar else ("x", "y", "z")
        self.wheel_axes: tuple[str, ...] = axes if actuation.kind == "wheels" else ()
        J = actuation.wheel_inertia
        for axis in self.wheel_axes:
            joint = model.addJoint(self.base_joint, WHEEL_JOINTS[axis](), pin.SE3.Identity(), f"wheel_{axis}")
            rotor = np.full(3, J / 2)  # a thin disk: J about its axis, J / 2 across
            rotor["xyz".index(axis)] = J
            model.appendBodyToJoint(joint, pin.Inertia(0.0, np.zeros(3), np.diag(rotor)), pin.SE3.Identity())
        super().__init__(model)
        self.capture = capture
        self.satellite_frame = model.getFrameId("satellite")
        self.satellite_body = capture.satellite.inertia
        self.satellite_wrench = BodyWrench.of(self.satellite_body)  # what grasp_map asks at every step
        self.arm_joints = vms.arm_joints
        self.arm_v = np.array([self.joint_index(n)[1] for n in vms.arm_joints])
        self.arm_q = np.array([self.joint_index(n)[0] for n in vms.arm_joints])
        self.wheel_v = np.arange(self.tree_nv, self.nv)
        # the hinge's joint (capture "hinge"): the satellite's rotation relative to the end-effector
        hinge = vms.kinematics.hinge_name
        self.hinge_joint = model.getJointId(hinge) if capture.capture == "hinge" else 0
        j = model.joints[self.hinge_joint] if self.hinge_joint else None
        self.hinge_v = np.arange(j.idx_v, j.idx_v + j.nv) if j is not None else np.zeros(0, int)
        # the base's angular velocity among v: the plane's theta0-dot; a free-flyer's body-axis omega
        stop = vms.base_v.stop
        self.base_angular = np.array([stop - 1]) if self.planar else np.arange(stop - 3, stop)
        self.base_linear = np.arange(stop - 3, stop - 1) if self.planar else np.arange(stop - 6, stop - 3)
        self.mass = float(sum(model.inertias[j].mass for j in range(model.njoints)))

    def initial_state(self, q_tree, v_tree) -> tuple[np.ndarray, np.ndarray]:
        """The stack's (q, v) for the tree's, the wheels at angle 0 holding no momentum (each
        rotor still in inertial space about its axis: its rate relative to the base is minus the
        base's spin about that axis)."""
        n = self.nv - self.tree_nv
        v = np.concatenate([v_tree, np.zeros(n)])
        if n:
            v[self.wheel_v] = -v[self.base_angular]
        return np.concatenate([q_tree, np.zeros(n)]), v

    def force_box(self, joint_torque: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) on the generalized force per velocity coordinate: +-joint_torque on the
        arm's joints, the wheels' and thrusters' limits where they act, [0, 0] elsewhere."""
        upper = np.zeros(self.nv)
        upper[self.arm_v] = joint_torque
        spec = self.actuation
        if spec.kind == "wheels":
            upper[self.wheel_v] = spec.wheel_torque
        elif spec.kind == "thrusters":
            upper[self.base_linear] = spec.thruster_force
            upper[self.base_angular] = spec.thruster_torque
        return -upper, upper

    def actuated(self, joint_torque: np.ndarray) -> np.ndarray:
        """The velocity coordinates some actuator drives (a nonzero box)."""
        return np.flatnonzero(self.force_box(joint_torque)[1] > 0)

    def wheel_momentum(self, q, v) -> np.ndarray:
        """Each wheel's axial angular momentum J (omega_base . axis + rotor rate) (N m s): what
        its capacity bounds, and what its motor torque alone changes (a symmetric rotor)."""
        if not self.wheel_axes:
            return np.zeros(0)
        v = np.asarray(v, float)
        return self.actuation.wheel_inertia * (v[self.base_angular] + v[self.wheel_v])  # base axes

    def satellite_angular_momentum(self, q, v) -> np.ndarray:
        """The satellite's angular momentum about its centre of mass, world axes: R I R^T omega."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        pin.forwardKinematics(self._model, self._data, q, v)
        oMf = pin.updateFramePlacement(self._model, self._data, self.satellite_frame)
        omega = pin.getFrameVelocity(self._model, self._data, self.satellite_frame, LWA).angular
        R = oMf.rotation
        return R @ self.satellite_body.rotational @ R.T @ omega

    def satellite_angular_velocity(self, q, v) -> np.ndarray:
        return self.frame_velocity(self.satellite_frame, q, v)[3:]

    def hinge_offset(self) -> np.ndarray:
        """The satellite's centre of mass from the hinge's point, in the hinge's frame (constant):
        the lever through which the hinge's force turns the satellite. Zero without a hinge."""
        if not self.hinge_joint:
            return np.zeros(3)
        placement = self._model.frames[self.satellite_frame].placement
        return placement.act(np.asarray(self.satellite_body.com, float))

    def hinge_wrench(self, q, v, a) -> np.ndarray:
        """The spatial force the hinge transmits to the satellite at (q, v, q-ddot), by RNEA
        (Pinocchio's data.f of its joint: the force its subtree needs), world axes, (force; moment
        about the hinge's point): an independent reading of the grasp wrench."""
        q, v, a = (np.asarray(x, float) for x in (q, v, a))
        pin.rnea(self._model, self._data, q, v, a)
        pin.forwardKinematics(self._model, self._data, q)  # RNEA works in local frames: oMi is not its
        oMi = self._data.oMi[self.hinge_joint]
        f = self._data.f[self.hinge_joint]
        return np.concatenate([oMi.rotation @ f.linear, oMi.rotation @ f.angular])

    def grasp_map(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """(W, w0): the grasp wrench (force; moment about the satellite's centre; world axes) is
        W q-ddot + w0 (`Multibody.body_wrench_map`)."""
        return self.body_wrench_map(self.satellite_frame, self.satellite_wrench, q, v)

    def least_energy_velocity(self, q, v, Minv) -> np.ndarray:
        """The velocity of least kinetic energy with the stack's momentum (A_G v, Pinocchio's
        centroidal map) and the satellite's angular velocity those of v: v* = M^-1 C^T (C M^-1 C^T)^-1
        C v, C = [A_G; J_omega] (Lagrange's condition for min 1/2 v^T M v subject to C v = C v). The
        motion the arm needs to carry the satellite's spin, without internal whirl."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        A_G = pin.computeCentroidalMap(self._model, self._data, q)
        J = pin.computeFrameJacobian(self._model, self._data, q, self.satellite_frame, LWA)[3:]
        C = np.vstack([A_G, J])
        return Minv @ C.T @ np.linalg.lstsq(C @ Minv @ C.T, C @ v, rcond=None)[0]

    def step_end(self, q, v, a, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The state after dt at constant acceleration a (on the configuration manifold): where a
        force held over a control step leaves the stack, to second order in dt."""
        q, v, a = np.asarray(q, float), np.asarray(v, float), np.asarray(a, float)
        return pin.integrate(self._model, q, dt * v + 0.5 * dt * dt * a), v + dt * a

    def mass_matrix_inverse(self, q) -> np.ndarray:
        return pin.computeMinverse(self._model, self._data, np.asarray(q, float)).copy()

    def free_accelerations(self, q, v) -> np.ndarray:
        """ABA at zero generalized force: the drift the actuators act against."""
        return pin.aba(self._model, self._data, np.asarray(q, float), np.asarray(v, float), np.zeros(self.nv)).copy()

    def difference(self, q0, q1) -> np.ndarray:
        """q1 (-) q0 on the configuration manifold (Pinocchio's `difference`), (nv,)."""
        return pin.difference(self._model, np.asarray(q0, float), np.asarray(q1, float))

    def frame_placement_of_joint(self, joint: int, q) -> np.ndarray:
        """A joint frame's origin in the world."""
        pin.forwardKinematics(self._model, self._data, np.asarray(q, float))
        return self._data.oMi[joint].translation.copy()

    def base_rotation(self, q) -> np.ndarray:
        pin.forwardKinematics(self._model, self._data, np.asarray(q, float))
        return self._data.oMi[self.base_joint].rotation.copy()

    def centre_of_mass(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """The stack's centre of mass and its velocity (world)."""
        pin.centerOfMass(self._model, self._data, np.asarray(q, float), np.asarray(v, float))
        return self._data.com[0].copy(), self._data.vcom[0].copy()

    def satellite_centre(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """The satellite's centre of mass and its velocity (world)."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        pin.forwardKinematics(self._model, self._data, q, v)
        oMf = pin.updateFramePlacement(self._model, self._data, self.satellite_frame)
        twist = pin.getFrameVelocity(self._model, self._data, self.satellite_frame, LWA)
        r = oMf.rotation @ self.satellite_body.com
        return oMf.translation + r, twist.linear + cross3(twist.angular, r)
