"""The README's figures, made again from the shipped scenarios: the space robot (3D) after its
weld capture and detumbled by the `qp` law within +-5 N m, and the thesis's Simulation 1 (its Figs
4.2/4.3, free motion).

    python scripts/readme_figures.py [DIR]       # default: docs/figures

Small PNGs (80 dpi) so that the repository stays light; `vmscap simulate --out` writes the same
figures at full size.
"""

from __future__ import annotations

import sys
from pathlib import Path

import vmscap
from vmscap import figures

ROOT = Path(__file__).resolve().parents[1]
DPI = 80


def main(out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    robot = vmscap.Scenario.load(ROOT / "models" / "scenarios" / "space_robot_capture.toml")
    space = robot.simulate()
    plane = vmscap.Scenario.load(ROOT / "models" / "scenarios" / "thesis_sim1.toml").simulate()
    made = {
        "space_robot_coordinates.png": figures.plot_coordinates(space),
        "space_robot_satellite.png": figures.plot_satellite(space),
        "space_robot_energy_momentum.png": figures.plot_energy_momentum(space),
        "space_robot_end_effector.png": figures.plot_end_effector_path(space),
        "space_robot_detumble.png": robot.detumble("qp", joint_torque_limit=5.0).plot(),
        "thesis_sim1_coordinates.png": figures.plot_coordinates(plane, title="Simulation 1, weld capture, free motion"),
    }
    written = []
    for name, fig in made.items():
        fig.savefig(out / name, dpi=DPI, format="png", bbox_inches="tight")
        written.append(out / name)
    return written


if __name__ == "__main__":
    for path in main(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "docs" / "figures"):
        print(f"wrote {path}")
