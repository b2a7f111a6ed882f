"""The capture plan's landscape figure (matplotlib's object API, as `vmscap.figures`)."""

from __future__ import annotations

import numpy as np

from ..figures import _figure, _save


def plot_landscape(plan, path=None):
    """Two panels: the objective's best over the self-motion against the grasp instant (the plan's
    instant and the scenario's own capture marked), and along the self-motion at the planned instant."""
    land = plan.landscape
    fig, (a, b) = _figure(1, 2, figsize=(10, 3.8))
    feasible = np.isfinite(land.best_over_self_motion)
    a.plot(land.times[feasible], land.best_over_self_motion[feasible], "o-", ms=3, label="best over the self-motion")
    a.axvline(plan.grasp_time, color="C3", lw=1, label=f"planned t = {plan.grasp_time:.2f} s")
    a.set_xlabel("grasp instant [s]")
    a.set_ylabel(plan.objective)
    a.set_title("over the grasp instant")
    a.legend(fontsize=8)
    ok = np.isfinite(land.objective_over_self_motion)
    b.plot(land.self_motion[ok], land.objective_over_self_motion[ok], "o-", ms=3)
    b.set_xlabel(f"self-motion: {land.parameter}")
    b.set_title(f"at t = {plan.grasp_time:.2f} s")
    fig.tight_layout()
    return _save(fig, path)
