"""`vmscap reproduce`: the thesis's Tables 6.1 and 6.2, computed again, beside the published values.

The thesis's setting (what reproduces its numbers): data from the free-base VMS with theta0, q1, q2
actuated (the base translation eliminated by the Schur complement), pinv capture, K_p = 1, xi = 1,
the controller holding a guessed mass of 500 ... 5000 kg; fit on the fixed-base model linearised
about the capture configuration, continuous cost over both joints on [0, 10] s, initial rates from
the data. The `nonlinear` column fits the full model that made the data.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

from .safeio import atomic_write

GUESSES = (500.0, 1000.0, 1500.0, 2000.0, 2500.0, 3000.0, 3500.0, 4000.0, 4500.0, 5000.0)
#: Tables 6.1 and 6.2 of the thesis: (discrete method, continuous method), kg, per guessed mass.
THESIS = {
    1: ((2866.06, 2920.21, 2949.45, 2970.11, 2986.09, 2999.16, 3010.29, 3020.04, 3028.79, 3036.77),
        (2864.48, 2920.38, 2949.72, 2969.52, 2986.22, 2997.87, 3010.44, 3018.57, 3028.93, 3035.47)),
    2: ((2770.30, 2862.58, 2913.02, 2949.30, 2977.09, 2999.18, 3017.32, 3032.64, 3045.89, 3057.56),
        (2759.61, 2874.43, 2881.21, 2918.53, 2996.60, 3017.16, 2957.75, 3028.08, 2992.76, 3144.85)),
}
TRUE_MASS = 3000.0


@dataclass(frozen=True)
class Row:
    simulation: int
    guess: float
    thesis_discrete: float
    thesis_continuous: float
    vmscap: float  # the thesis's pipeline
    nonlinear: float
    nonlinear_std: float

    @property
    def deviation(self) -> float:
        """vmscap against the thesis's discrete column, relative."""
        return (self.vmscap - self.thesis_discrete) / self.thesis_discrete

    @property
    def nonlinear_error(self) -> float:
        return (self.nonlinear - TRUE_MASS) / TRUE_MASS


def mass_tables(progress=None) -> list[Row]:
    from .identify import identify, simulate_measurements
    from .models import models_dir
    from .scenario import Scenario

    rows = []
    for sim in (1, 2):
        sc = Scenario.load(models_dir() / "scenarios" / f"thesis_sim{sim}_control.toml").with_simulation(capture="pinv")
        for k, guess in enumerate(GUESSES):
            meas = simulate_measurements(sc, guess)
            pipeline = identify(sc, meas, guess, "coupled-continuous")
            exact = identify(sc, meas, guess, "nonlinear")
            rows.append(Row(sim, guess, THESIS[sim][0][k], THESIS[sim][1][k], pipeline.mass, exact.mass, exact.mass_std))
            if progress is not None:
                progress()
    return rows


HEADER = ("guess_kg", "thesis_discrete_kg", "thesis_continuous_kg", "vmscap_kg", "deviation_pct",
          "nonlinear_kg", "nonlinear_error_pct")


def _values(r: Row) -> tuple:
    return (r.guess, r.thesis_discrete, r.thesis_continuous, r.vmscap, 100 * r.deviation, r.nonlinear,
            100 * r.nonlinear_error)


def to_csv(rows: list[Row]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(HEADER)
    for r in rows:
        w.writerow([f"{x:.6g}" if isinstance(x, float) else x for x in _values(r)])
    return buf.getvalue()


def to_markdown(rows: list[Row]) -> str:
    out = []
    for sim in sorted({r.simulation for r in rows}):
        out.append(f"### Table 6.{sim}: Simulation {sim}, q2,0 = pi/2, true mass {TRUE_MASS:g} kg\n")
        out.append("| guess | thesis, discrete | thesis, continuous | vmscap (thesis pipeline) | deviation from discrete "
                   "| vmscap `nonlinear` | its error |")
        out.append("| ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
        for r in (r for r in rows if r.simulation == sim):
            out.append(f"| {r.guess:g} kg | {r.thesis_discrete:.2f} | {r.thesis_continuous:.2f} | {r.vmscap:.2f} | "
                       f"{100 * r.deviation:+.3f} % | {r.nonlinear:.2f} | {100 * r.nonlinear_error:+.1e} % |")
        out.append("")
    return "\n".join(out)


def write(out_dir: Path, rows: list[Row]) -> list[Path]:
    out_dir = Path(out_dir)
    written = [atomic_write(out_dir / "tables.md", to_markdown(rows))]
    for sim in (1, 2):
        written.append(atomic_write(out_dir / f"table_6_{sim}.csv", to_csv([r for r in rows if r.simulation == sim])))
    return written
