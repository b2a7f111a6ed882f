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

from .paths import shipped_scenario
from .procs import WallTimeExceeded
from .safeio import atomic_write
from .scenario import Scenario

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

    def values(self) -> tuple:
        """The row's columns, in the order of HEADER."""
        return (self.guess, self.thesis_discrete, self.thesis_continuous, self.vmscap, 100 * self.deviation,
                self.nonlinear, 100 * self.nonlinear_error)

    def to_dict(self) -> dict:
        return {**dict(zip(HEADER, self.values())), "simulation": self.simulation}


def mass_tables(progress=None) -> list[Row]:
    from .identify import identify, simulate_measurements
    rows = []
    for sim in (1, 2):
        sc = Scenario.load(shipped_scenario(f"thesis_sim{sim}_control.toml")).with_simulation(capture="pinv")
        for k, guess in enumerate(GUESSES):
            meas = simulate_measurements(sc, guess)
            pipeline = identify(sc, meas, guess, "coupled-continuous")
            exact = identify(sc, meas, guess, "nonlinear")
            rows.append(Row(sim, guess, THESIS[sim][0][k], THESIS[sim][1][k], pipeline.mass, exact.mass,
                            float("nan") if exact.mass_std is None else exact.mass_std))
            if progress is not None:
                progress()
    return rows


HEADER = ("guess_kg", "thesis_discrete_kg", "thesis_continuous_kg", "vmscap_kg", "deviation_pct",
          "nonlinear_kg", "nonlinear_error_pct")


def to_csv(rows: list[Row]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(HEADER)
    for r in rows:
        w.writerow([f"{x:.6g}" if isinstance(x, float) else x for x in r.values()])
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
    """The tables as Markdown and CSV."""
    out_dir = Path(out_dir)
    written = [atomic_write(out_dir / "tables.md", to_markdown(rows))]
    for sim in (1, 2):
        written.append(atomic_write(out_dir / f"table_6_{sim}.csv", to_csv([r for r in rows if r.simulation == sim])))
    return written


TABLE_FILES = ("tables.md", "table_6_1.csv", "table_6_2.csv")


# --- the figures ---------------------------------------------------------------------------------

#: q2,0 of the configurations the thesis compares in §6.1 (q1,0 = 0; Simulation 2 skips the singular q2,0 = 0).
CONFIGS = (0.0, 0.7853981633974483, 1.5707963267948966, 2.356194490192345)
CONFIG_LABELS = {0.0: "q2,0 = 0", 0.7853981633974483: "q2,0 = pi/4", 1.5707963267948966: "q2,0 = pi/2",
                 2.356194490192345: "q2,0 = 3pi/4"}
DECOUPLED = ("position-roots", "mass-fit", "derivative-roots", "damping-fit")


def _thesis_scenario(sim: int):
    return Scenario.load(shipped_scenario(f"thesis_sim{sim}_control.toml")).with_simulation(capture="pinv")


def _configs(sim: int):
    return [c for c in CONFIGS if not (sim == 2 and c == 0.0)]


def _at(sc, q2):
    p0 = sc.p0.copy()
    p0[3], p0[4] = 0.0, q2
    return sc.at_configuration(p0)


def figures(out_dir: Path, progress=None) -> list[tuple[str, str, str]]:
    """Every figure of chapters 4-6 and Appendix C that the rigid model reproduces: a list of
    (thesis figure, file name, what it shows)."""
    import numpy as np

    from . import figures as fig
    from .errors import VmscapError
    from .identify import identify, linearise, simulate_measurements
    from .identify.velocity import COMPONENTS

    out_dir = Path(out_dir)
    tick = progress or (lambda: None)
    index = []

    def add(figure, name, what, _drawn):
        index.append((figure, name, what))
        tick()

    scs = {n: _thesis_scenario(n) for n in (1, 2)}
    free = {n: scs[n].simulate(control=False) for n in (1, 2)}
    add("4.1", "configuration.png", "VMS and satellite at capture and after 10 s of free motion, Simulations 1 and 2",
        fig.plot_configuration(scs[1].system, [free[1], free[2]], out_dir / "configuration.png",
                               ["Simulation 1 (west to east)", "Simulation 2 (north to south)"]))
    for n, number in ((1, "4.2"), (2, "4.3")):
        add(number, f"coordinates_sim{n}.png", f"coordinates after the capture, no control, Simulation {n}",
            fig.plot_coordinates(free[n], out_dir / f"coordinates_sim{n}.png", [f"Simulation {n}, free motion"]))
    for n, number in ((1, "4.5"), (2, "4.6")):
        runs = [scs[n].with_control(damping_ratio=xi).simulate() for xi in (0.5, 1.0, 1.5)]
        add(number, f"damping_sim{n}.png", f"controlled motion for xi = 0.5, 1, 1.5, Simulation {n}",
            fig.plot_coordinates(runs, out_dir / f"damping_sim{n}.png", [f"xi = {xi:g}" for xi in (0.5, 1.0, 1.5)],
                                 title=f"Damping-ratio comparison, Simulation {n}"))

    _flexible_figures(out_dir, add, fig)

    guesses = GUESSES
    t = None
    responses = {}
    for g in guesses[::2]:
        meas = simulate_measurements(scs[1], g)
        t = meas.t
        responses[f"guess {g:g} kg"] = meas.channel("q1")
    add("5.2", "parametric_sim1.png", "q1(t) for several guessed masses (true 3000 kg), Simulation 1",
        fig.plot_curves(t, {"q1, Simulation 1": responses}, out_dir / "parametric_sim1.png", "q1 [rad]",
                        "Response against the guessed mass"))
    clean = simulate_measurements(scs[1], 2000.0)
    noisy = simulate_measurements(scs[1], 2000.0, noise=0.005, seed=1)
    add("5.3", "noisy_sim1.png", "q1 with white noise N(0, 0.005^2) rad, guess 2000 kg",
        fig.plot_curves(clean.t, {"q1, Simulation 1": {"data with noise": noisy.channel("q1"),
                                                      "without noise": clean.channel("q1")}},
                        out_dir / "noisy_sim1.png", "q1 [rad]", "Noisy measurements (Fig. 5.3)",
                        styles={"data with noise": {"lw": 0.6, "alpha": 0.8}}))

    for n, lin_fig, approx_fig in ((1, "6.2", "6.3"), (2, "C.1", "C.2")):
        lin_panels, approx_panels = {}, {}
        for q2 in _configs(n):
            sc = _at(scs[n], q2)
            meas = simulate_measurements(sc, 2000.0)
            model = linearise(sc, 2000.0, sc.spec.control)
            rate0 = sc.impact().vms_velocity[3:5]
            coupled = model.response(TRUE_MASS, meas.t, rate0)
            for i, joint in enumerate(model.names):
                label = f"{CONFIG_LABELS[q2]}, {joint}"
                lin_panels[label] = {"nonlinear": meas.channel(joint), "linearised": coupled[:, i]}
                approx_panels[label] = {"linearised, coupled": coupled[:, i],
                                        "decoupled (5.11)": model.decoupled_response(i, TRUE_MASS, meas.t, rate0[i])}
        add(lin_fig, f"linearisation_sim{n}.png", f"nonlinear vs linearised response, guess 2000 kg, Simulation {n}",
            fig.plot_curves(meas.t, lin_panels, out_dir / f"linearisation_sim{n}.png", "angle [rad]",
                            f"Linearisation error, Simulation {n}"))
        add(approx_fig, f"approximation_sim{n}.png", f"coupled vs decoupled linear response, Simulation {n}",
            fig.plot_curves(meas.t, approx_panels, out_dir / f"approximation_sim{n}.png", "angle [rad]",
                            f"Approximation error, Simulation {n}"))

    decoupled_figs = {1: ("6.4", "6.5", "6.6", "6.7"), 2: ("C.3", "C.4", "C.5", "C.6")}
    coupled_figs = {1: "6.9", 2: "6.10"}
    velocity_figs = {1: "6.11", 2: "6.12"}
    for n in (1, 2):
        masses: dict[str, dict[str, list[float]]] = {m: {} for m in (*DECOUPLED, "coupled-continuous")}
        vel_err = {}
        for q2 in _configs(n):
            sc = _at(scs[n], q2)
            for m in masses:
                masses[m][CONFIG_LABELS[q2]] = []
            errs: dict[str, list[float]] = {c: [] for c in COMPONENTS[:2]}
            for g in guesses:
                meas = simulate_measurements(sc, g, channels=("x_b", "y_b", "theta0", "q1", "q2"))
                for m in masses:
                    try:
                        masses[m][CONFIG_LABELS[q2]].append(identify(sc, meas, g, m).mass)
                    except WallTimeExceeded:
                        raise
                    except VmscapError:  # a joint that does not move, a method without a root: a gap
                        masses[m][CONFIG_LABELS[q2]].append(np.nan)
                est = identify(sc, meas, g, "coupled-continuous").velocity.values
                truth = sc.psidot0
                for k, c in enumerate(COMPONENTS[:2]):  # (6.1) relative where the truth is non-zero, (6.2) absolute
                    e = abs(est[k] - truth[k])
                    errs[c].append(100 * (e / abs(truth[k]) if truth[k] else e))
            if q2 in (CONFIGS[1], CONFIGS[2]):
                for c in errs:
                    vel_err[f"{CONFIG_LABELS[q2]}, {c}"] = errs[c]
            tick()
        for m, number in zip(DECOUPLED, decoupled_figs[n]):
            add(number, f"mass_{m}_sim{n}.png", f"retrieved mass vs guess, {m}, Simulation {n}",
                fig.plot_versus_guess(guesses, masses[m], out_dir / f"mass_{m}_sim{n}.png", "retrieved mass [kg]",
                                      f"{m}, Simulation {n}", reference=TRUE_MASS))
        add("6.8" if n == 1 else "-", f"mass_decoupled_sim{n}.png", f"the four decoupled methods at q2,0 = pi/2, Simulation {n}",
            fig.plot_versus_guess(guesses, {m: masses[m][CONFIG_LABELS[CONFIGS[2]]] for m in DECOUPLED},
                                  out_dir / f"mass_decoupled_sim{n}.png", "retrieved mass [kg]",
                                  f"Decoupled methods, q2,0 = pi/2, Simulation {n}", reference=TRUE_MASS))
        add(coupled_figs[n], f"mass_coupled_sim{n}.png", f"retrieved mass vs guess, coupled-continuous, Simulation {n}",
            fig.plot_versus_guess(guesses, masses["coupled-continuous"], out_dir / f"mass_coupled_sim{n}.png",
                                  "retrieved mass [kg]", f"Coupled method, Simulation {n}", reference=TRUE_MASS))
        add(velocity_figs[n], f"velocity_error_sim{n}.png", f"velocity retrieval error (6.1)/(6.2), Simulation {n}",
            fig.plot_versus_guess(guesses, vel_err, out_dir / f"velocity_error_sim{n}.png", "error [%]",
                                  f"Velocity retrieval error, Simulation {n}"))
    return index


def _flexible_figures(out_dir: Path, add, fig) -> None:
    """Figs 4.8-4.13: the assumed-modes VMS with the beam's distributed coupling (Table 4.4, the
    scenario files' one mode per link) after a weld capture, free and with q1, q2 controlled; over a
    60 s window (Figs 4.10, 4.13) the links' tip deflections beside the thesis's tip-lumped model's."""
    from dataclasses import replace

    import numpy as np

    from .config import ControlSpec
    from .elastic import tip_deflections

    flex = {n: Scenario.load(shipped_scenario(f"thesis_sim{n}_flexible.toml")) for n in (1, 2)}
    spec = flex[1].spec
    assert spec.flexible is not None  # the shipped flexible scenario
    lumped = Scenario.from_spec(replace(spec, flexible=replace(spec.flexible, model="tip-lumped")))
    arm = ControlSpec(actuated=("q1", "q2"), kp=1.0, damping_ratio=1.0)
    for control, numbers, how in ((False, ("4.8", "4.9", "4.10"), "no control"),
                                  (arm, ("4.11", "4.12", "4.13"), "q1, q2 controlled")):
        kind = "free" if control is False else "control"
        for n in (1, 2):
            traj = flex[n].simulate(control=control)
            add(numbers[n - 1], f"flexible_{kind}_sim{n}.png",
                f"flexible links, coordinates after the capture, {how}, Simulation {n}",
                fig.plot_coordinates(traj, out_dir / f"flexible_{kind}_sim{n}.png",
                                     [f"Simulation {n}, {how}"], title=f"Flexible links, {how}, Simulation {n}"))
        panels: dict[str, dict] = {"link 1": {}, "link 2": {}}
        t = None
        for label, sc in (("distributed coupling", flex[1]), ("tip-lumped (the thesis's)", lumped)):
            run = sc.with_simulation(duration=60.0).run(control=control)
            t = run.t
            tips = np.array([tip_deflections(run.model.tree, q) for q in run.q])  # type: ignore[attr-defined]
            panels["link 1"][label], panels["link 2"][label] = tips[:, 0], tips[:, 1]
        name = f"flexible_window_{kind}_sim1.png"
        add(numbers[2], name, f"tip deflections over 60 s, {how}, Simulation 1, against the tip-lumped model",
            fig.plot_curves(t, panels, out_dir / name, "tip deflection [m]",
                            f"Tip deflections, {how}, Simulation 1 (60 s)",
                            styles={label: {"lw": 0.5} for label in panels["link 1"]}))


#: Progress ticks of `figures`: one per figure (31) and one per configuration swept for Figs 6.4-6.12.
FIGURE_TICKS = 31 + sum(len(_configs(n)) for n in (1, 2))


def index_markdown(index) -> str:
    lines = ["# vmscap reproduction of the thesis's figures and tables", "",
             "| thesis | file | what it shows |", "| --- | --- | --- |"]
    lines += [f"| Fig. {f} | [{name}]({name}) | {what} |" if f != "-" else f"| (extra) | [{name}]({name}) | {what} |"
              for f, name, what in index]
    lines += ["| Table 6.1 | [table_6_1.csv](table_6_1.csv), [tables.md](tables.md) | retrieved mass vs guess, Simulation 1 |",
              "| Table 6.2 | [table_6_2.csv](table_6_2.csv), [tables.md](tables.md) | retrieved mass vs guess, Simulation 2 |",
              "", "Figs 4.4 (a block diagram) and 4.7 (forces on a beam element) are diagrams. Figs 4.8-4.13 use "
              "the assumed-modes links of Table 4.4 with weld capture (the other figures: the thesis's pinv).", ""]
    return "\n".join(lines)
