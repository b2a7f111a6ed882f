"""The minimum-time detumbling search as users call it: the 7-DoF space robot rigidised within +-5 N m
(free-floating), the same under a 3 N m bound on the grasp moment (joints +-50 N m), and Vyas et al.'s
planar chaser (2022: 100 kg, links 10 / 8 / 4 kg, a 50 kg, 3 kg m^2 target at 5 deg/s; joints 0.5 N m,
base 2.5 N m and 2 N) brought to rest.

    python scripts/bench_detumble.py [--repeat 3]

Each row: the median wall time of the whole search (bisection, solves and the re-simulation), the time to
rest against its estimate, the solver's iterations and the plan-re-simulation gap; "bound" is the
closed form where one exists: under the grasp bound, |dh| / tau_b with dh the satellite's momentum change
about its centre of mass in the re-simulation (Aghili 2009).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pinocchio as pin

import vmscap
from vmscap.detumble.optimal import plan_min_time


def space_robot():
    sc = vmscap.Scenario.load(vmscap.models_dir() / "scenarios" / "space_robot_capture.toml")
    post = sc.captured("weld")
    q0, v0 = post.initial_state(sc.impact("weld"))
    upper = np.r_[np.zeros(6), 5.0 * np.ones(7)]
    return dict(model=post.tree.pinocchio_model, q0=q0, v0=v0, lower=-upper, upper=upper, target="rigidise",
                arm_v=np.arange(6, 13), tolerance=1e-3, horizon_cap=30.0, node_dt=0.05, time_tolerance=1e-2)


def space_robot_grasp():
    sc = vmscap.Scenario.load(vmscap.models_dir() / "scenarios" / "space_robot_capture.toml")
    post = sc.captured("weld")
    q0, v0 = post.initial_state(sc.impact("weld"))
    upper = np.r_[np.zeros(6), 50.0 * np.ones(7)]
    return dict(model=post.tree.pinocchio_model, q0=q0, v0=v0, lower=-upper, upper=upper, target="rigidise",
                arm_v=np.arange(6, 13), tolerance=1e-3, horizon_cap=30.0, node_dt=0.05, time_tolerance=1e-2,
                stall_window=20, grasp_frame=post.satellite_frame,
                grasp_inertia=post.satellite.pinocchio_model.inertias[1], grasp_moment_limit=3.0)


def satellite_momentum(model, frame: int, inertia, x) -> np.ndarray:
    """The satellite's angular momentum about its centre of mass, world axes."""
    d = model.createData()
    pin.forwardKinematics(model, d, x[: model.nq], x[model.nq:])
    local = pin.SE3(np.eye(3), inertia.lever).actInv(inertia * pin.getFrameVelocity(model, d, frame, pin.LOCAL))
    return pin.updateFramePlacement(model, d, frame).rotation @ local.angular


def vyas_planar():
    """Vyas et al.'s masses and limits; the link lengths (1, 1, 0.5 m) are this script's own."""
    m = pin.Model()
    m.gravity = pin.Motion.Zero()
    jx = m.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "base_x")
    jy = m.addJoint(jx, pin.JointModelPY(), pin.SE3.Identity(), "base_y")
    jt = m.addJoint(jy, pin.JointModelRZ(), pin.SE3.Identity(), "base_theta")
    m.appendBodyToJoint(jt, pin.Inertia(100.0, np.zeros(3), np.diag([10.0, 10.0, 16.7])), pin.SE3.Identity())
    parent, at = jt, pin.SE3(np.eye(3), np.array([0.5, 0.0, 0.0]))
    for i, (mass, length) in enumerate([(10.0, 1.0), (8.0, 1.0), (4.0, 0.5)]):
        j = m.addJoint(parent, pin.JointModelRZ(), at, f"joint{i + 1}")
        rod = mass * length**2 / 12
        m.appendBodyToJoint(j, pin.Inertia(mass, np.array([length / 2, 0, 0]), np.diag([1e-3, rod, rod])),
                            pin.SE3.Identity())
        parent, at = j, pin.SE3(np.eye(3), np.array([length, 0.0, 0.0]))
    m.appendBodyToJoint(parent, pin.Inertia(50.0, np.array([1.0, 0, 0]), 3.0 * np.eye(3)), pin.SE3.Identity())
    upper = np.array([2.0, 2.0, 2.5, 0.5, 0.5, 0.5])
    return dict(model=m, q0=np.array([0.0, 0.0, 0.0, 0.6, -0.9, 0.4]), v0=np.r_[np.zeros(5), np.deg2rad(5.0)],
                lower=-upper, upper=upper, target="rest", tolerance=1e-3, horizon_cap=120.0, node_dt=0.5,
                time_tolerance=2e-2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"{'case':<26} {'wall s':>8} {'T s':>8} {'estimate s':>11} {'bound s':>8} {'iterations':>10} "
          f"{'solves':>6} {'gap':>9}")
    cases = (("space robot +-5 N m", space_robot()), ("space robot grasp 3 N m", space_robot_grasp()),
             ("Vyas planar, to rest", vyas_planar()))
    for name, case in cases:
        kw = dict(case)
        model, q0, v0, lower, upper = (kw.pop(k) for k in ("model", "q0", "v0", "lower", "upper"))
        walls, plan = [], None
        for _ in range(args.repeat):
            t = time.perf_counter()
            plan = plan_min_time(model, q0, v0, lower, upper, **kw)
            walls.append(time.perf_counter() - t)
        assert plan is not None
        bound = float("nan")
        if "grasp_moment_limit" in kw:
            dh = (satellite_momentum(model, kw["grasp_frame"], kw["grasp_inertia"], plan.resimulated[-1])
                  - satellite_momentum(model, kw["grasp_frame"], kw["grasp_inertia"], plan.resimulated[0]))
            bound = float(np.linalg.norm(dh)) / kw["grasp_moment_limit"]
        print(f"{name:<26} {statistics.median(walls):8.2f} {plan.horizon:8.3f} {plan.estimate:11.3f} {bound:8.3f} "
              f"{plan.iterations:10d} {plan.solves:6d} {plan.resimulation_gap:9.1e}")


if __name__ == "__main__":
    main()
