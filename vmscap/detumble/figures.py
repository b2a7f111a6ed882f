"""The detumbling's figure: one function, matplotlib's object API (no pyplot), as `vmscap.figures`."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..figures import save_png


def plot_detumble(result, path=None):
    """Four panels against time: the target velocities (with the tolerance), the arm's torques over
    their limits, the grasp wrench's magnitudes (with their bounds), the stack's angular momentum
    (body + wheels; and the wheels')."""
    fig = Figure(figsize=(7.5, 10))
    axes = fig.subplots(4, 1, sharex=True)
    t = result.t
    ax = axes[0]
    for i in result.target_v:
        ax.semilogy(t, np.abs(result.v[:, i]) + 1e-16, lw=1)
    ax.axhline(result.tolerance, color="k", ls="--", lw=0.8, label="tolerance")
    if result.time_to_rest is not None:
        ax.axvline(result.time_to_rest, color="tab:red", ls=":", lw=1, label=f"rest at {result.time_to_rest:.4g} s")
    ax.set_ylabel("|target rate| [rad/s]")
    ax.legend(fontsize=7)
    ax = axes[1]
    for j, name in enumerate(result.joint_names):
        ax.step(t, result.joint_torque[:, j] / result.joint_torque_limit[j], where="post", lw=1, label=name)
    ax.axhline(1, color="k", ls="--", lw=0.8)
    ax.axhline(-1, color="k", ls="--", lw=0.8)
    ax.set_ylabel("torque / limit")
    ax.legend(fontsize=6, ncol=4)
    ax = axes[2]
    ax.plot(t, np.linalg.norm(result.grasp[:, :3], axis=1), label="|force| [N]")
    ax.plot(t, np.linalg.norm(result.grasp[:, 3:], axis=1), label="|moment| [N m]")
    for bound, style in ((result.grasp_force_limit, "C0"), (result.grasp_moment_limit, "C1")):
        if bound is not None:
            ax.axhline(bound, color=style, ls="--", lw=0.8)
    ax.set_ylabel("grasp wrench")
    ax.legend(fontsize=7)
    ax = axes[3]
    for i, axis in enumerate("xyz"):
        ax.plot(t, result.angular_momentum[:, i], label=f"h_{axis} (body + wheels)")
    for i in range(result.wheel_momentum.shape[1]):
        ax.plot(t, result.wheel_momentum[:, i], ls="--", label=f"wheel {i + 1}")
    ax.set_ylabel("angular momentum [N m s]")
    ax.set_xlabel("time after capture [s]")
    ax.legend(fontsize=6, ncol=3)
    axes[0].set_title(f"Detumbling: law {result.law}, actuation {result.actuation.kind}")
    fig.tight_layout()
    return save_png(fig, path)
