"""A capture case in a few lines: the thesis's Simulation 1 with each capture model.

    python scripts/capture_case.py
"""

import vmscap

sc = vmscap.Scenario.load()  # the thesis's Simulation 1, shipped with vmscap
for capture in ("pinv", "weld", "hinge"):
    hit = sc.impact(capture=capture)
    traj = sc.simulate(capture=capture, duration=10.0)
    dL = hit.angular_momentum.after[2] - hit.angular_momentum.before[2]
    print(f"{capture:5s}  q1-dot {hit.vms_velocity[3]:+.6f}  q2-dot {hit.vms_velocity[4]:+.6f} rad/s  "
          f"energy lost {hit.energy_loss:7.2f} J  angular momentum change {dL:+.2e} N m s  "
          f"q after 10 s {traj.p[-1, 3]:+.4f} {traj.p[-1, 4]:+.4f} rad")
