"""The flexible links' figures of the README: convergence, conservation, frequencies, stiff runs.

    python scripts/flexible_study.py --part convergence    # Sim 1, free, t = 10 s: ~25 min (the chains)
    python scripts/flexible_study.py --part conservation   # modes 1-4 x Sim 1, 2 x free, q1, q2 held: 60 s each, ~1 h
    python scripts/flexible_study.py --part conservation --modes 3 4
    python scripts/flexible_study.py --part stiff          # damped segments chains, 60 s, implicit: ~1 min
    python scripts/flexible_study.py --part all --out study/

Each part prints a Markdown table (and with --out writes it and the numbers as JSON). Every model is
the shipped scenario's with [flexible] changed; the tolerances are the scenario's (rtol 1e-10,
atol 1e-12) unless a part says otherwise. Wall times are this machine's, one process.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

import vmscap
from vmscap.config import parse_control
from vmscap.elastic import dominant_frequencies, elastic_frequencies, tip_deflections
from vmscap.errors import SimulationError
from vmscap.models import models_dir

SCENARIOS = models_dir() / "scenarios"
ARM = {"actuated": ["q1", "q2"], "kp": 1.0, "damping_ratio": 1.0}


def scenario(sim: int, **flexible):
    """Simulation `sim` with flexible links ([flexible] changed), or the rigid model (flexible=None)."""
    if flexible.get("model") == "rigid":
        return vmscap.Scenario.load(SCENARIOS / f"thesis_sim{sim}.toml")
    sc = vmscap.Scenario.load(SCENARIOS / f"thesis_sim{sim}_flexible.toml")
    return vmscap.Scenario.from_spec(replace(sc.spec, flexible=replace(sc.spec.flexible, **flexible)))


def run(sc, duration: float, control=False, output_step: float = 1e-3, **settings):
    start = time.perf_counter()
    hit, dyn, _, t, Q, V = sc.with_simulation(duration=duration, output_step=output_step, **settings).run(
        capture="weld", control=control)
    return hit, dyn, t, Q, V, time.perf_counter() - start


def hann_mean(t, y, centre: float, half: float) -> float:
    """The Hann-weighted mean of y over [centre - half, centre + half]: the slow part of a signal
    that vibrates many times in the window."""
    k = (t >= centre - half) & (t <= centre + half)
    w = np.hanning(k.sum())
    return float(np.sum(y[k] * w) / np.sum(w))


# --- convergence ---------------------------------------------------------------------------------

CONVERGENCE_MODELS = [("rigid", {"model": "rigid"}), ("tip-lumped, 1 mode", {"model": "tip-lumped", "modes": 1})]
CONVERGENCE_MODELS += [(f"assumed modes, {n}", {"modes": n}) for n in (1, 2, 3, 4)]
CONVERGENCE_MODELS += [("assumed modes, 4, chain of 40", {"modes": 4, "segments": 40})]


def convergence(chains=(10, 20), at: float = 10.0, half: float = 0.5) -> dict:
    """Sim 1, free motion after a weld capture: q1, q2 and the tips' deflections at t = `at`, their
    slow parts (Hann means over at +- half) and the deflections' RMS over the window."""
    rows = []
    models = CONVERGENCE_MODELS + [(f"segments, N = {n}", {"model": "segments", "segments": n}) for n in chains]
    for label, flexible in models:
        sc = scenario(1, **flexible)
        try:
            hit, dyn, t, Q, V, wall = run(sc, at + half)
        except SimulationError as exc:
            rows.append({"model": label, "refused": str(exc)})
            print(f"{label}: refused: {exc}", flush=True)
            continue
        names = dyn.coordinate_names
        q1, q2 = Q[:, names.index("q1")], Q[:, names.index("q2")]
        tips = np.array([tip_deflections(dyn.tree, q) for q in Q])
        k = np.searchsorted(t, at)
        window = (t >= at - half) & (t <= at + half)
        row = {"model": label, "q1": float(q1[k]), "q2": float(q2[k]), "tip1": float(tips[k, 0]), "tip2": float(tips[k, 1]),
               "q1_slow": hann_mean(t, q1, at, half), "q2_slow": hann_mean(t, q2, at, half),
               "tip1_rms": float(np.sqrt(np.mean(tips[window, 0] ** 2))), "tip2_rms": float(np.sqrt(np.mean(tips[window, 1] ** 2))),
               "kinetic_energy_after_impact": float(hit.kinetic_energy.after), "wall_s": wall}
        rows.append(row)
        print(f"{label}: {row}", flush=True)
    return {"at": at, "half_window": half, "rows": rows}


def convergence_markdown(result) -> str:
    rows = [r for r in result["rows"] if "refused" not in r]
    ref = rows[-1]
    out = [f"Sim 1, weld, free; at t = {result['at']:g} s; slow part = Hann mean over ±{result['half_window']:g} s; "
           f"differences against the last row ({ref['model']}).", "",
           "| model | q1 (rad) | q2 (rad) | tip 1 (mm) | tip 2 (mm) | slow q1 − ref | slow q2 − ref | tip RMS 1, 2 (mm) "
           "| KE after impact (J) | wall (s) |", "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        out.append(f"| {r['model']} | {r['q1']:.6f} | {r['q2']:.6f} | {1e3 * r['tip1']:.3f} | {1e3 * r['tip2']:.3f} | "
                   f"{r['q1_slow'] - ref['q1_slow']:+.1e} | {r['q2_slow'] - ref['q2_slow']:+.1e} | "
                   f"{1e3 * r['tip1_rms']:.3f}, {1e3 * r['tip2_rms']:.4f} | {r['kinetic_energy_after_impact']:.2f} | {r['wall_s']:.1f} |")
    for r in result["rows"]:
        if "refused" in r:
            out.append(f"| {r['model']} | refused: {r['refused'].split(': the model is stiff')[0]} | | | | | | | | |")
    return "\n".join(out)


# --- conservation and frequencies ------------------------------------------------------------------

def spread(x) -> float:
    x = np.atleast_2d(np.asarray(x).T).T
    return float(np.ptp(x, axis=0).max() / np.abs(x).max())


def matched(peaks, linear):
    """Each spectral peak with the nearest linearised frequency and their relative difference."""
    return [(float(w), float(linear[np.argmin(np.abs(linear - w))]),
             float(np.min(np.abs(linear - w)) / w)) for w in peaks]


def describe(peak: float, linear, peaks, output_step: float = 1e-3) -> str:
    """A spectral peak as its distance to the nearest linearised frequency; beyond 1 %, as what it is:
    a linearised frequency above the samples' Nyquist frequency folded back (aliased), a harmonic
    k w or combination w_i + w_j of stronger measured peaks (the large vibration's nonlinearity)."""
    linear = np.asarray(linear)
    error = float(np.min(np.abs(linear - peak)) / peak)
    if error <= 1e-2:
        return f"{peak:.2f} ({100 * error:.2f} %)"
    nyquist = np.pi / output_step
    for w in linear[linear > nyquist]:
        folded = abs((w + nyquist) % (2 * nyquist) - nyquist)
        if abs(folded - peak) <= 1e-2 * peak:
            return f"{peak:.2f} (= {w:.2f} aliased by the {1 / output_step:g} Hz samples)"
    stronger = list(peaks[: list(peaks).index(peak)])
    tones = {f"{k} × {w:.2f}": k * w for w in stronger for k in (2, 3, 4)}
    tones.update({f"{a:.2f} + {b:.2f}": a + b for i, a in enumerate(stronger) for b in stronger[i:]})
    if tones:
        name, tone = min(tones.items(), key=lambda item: abs(item[1] - peak))
        if abs(tone - peak) <= 1e-2 * peak:
            return f"{peak:.2f} (= {name})"
    return f"{peak:.2f} ({100 * error:.2f} %: unexplained)"


def conservation(modes=(1, 2, 3, 4), sims=(1, 2), duration: float = 60.0) -> dict:
    """60 s of each: kinetic + elastic energy (free), momenta (free and q1, q2 held); the spectra of the
    elastic coordinates (free: the first 2 s, the arm swinging slowly; held: from 10 s, once the
    joints are back) against the captured system's linearised frequencies."""
    rows = []
    for n in modes:
        for sim in sims:
            sc = scenario(sim, modes=n)
            for held in (False, True):
                control = parse_control(ARM, sc.spec.path) if held else False
                hit, dyn, t, Q, V, wall = run(sc, duration, control)
                body = dyn.tree
                energy = np.array([body.kinetic_energy(q, v) + body.elastic_energy(q) for q, v in zip(Q, V)])
                momenta = [body.momentum(q, v) for q, v in zip(Q, V)]
                q0 = dyn.initial_state(hit)[0]
                linear = elastic_frequencies(body, q0, held=("q1", "q2") if held else ())
                elastic = [i for i, name in enumerate(dyn.coordinate_names) if name in sc.vms.built.elastic]
                k = (t >= 10.0) if held else (t <= 2.0)
                peaks = dominant_frequencies(t[k], Q[k][:, elastic], count=len(linear), floor=1e-2)
                row = {"modes": n, "sim": sim, "motion": "q1, q2 held" if held else "free", "wall_s": wall,
                       "energy_spread": None if held else spread(energy),
                       "linear_momentum_spread": spread([m[0] for m in momenta]),
                       "angular_momentum_spread": spread([m[1] for m in momenta]),
                       "linearised": linear.tolist(), "peaks": matched(peaks, linear)}
                rows.append(row)
                print(f"modes {n}, Sim {sim}, {row['motion']}: {row}", flush=True)
    return {"duration": duration, "rows": rows}


def conservation_markdown(result) -> str:
    out = [f"{result['duration']:g} s after a weld capture, rtol 1e-10, atol 1e-12; spreads are peak-to-peak over the "
           "run relative to the largest value; frequencies in rad/s, the spectrum's peaks (≥ 1 % of the strongest) "
           "with the relative distance to the nearest linearised frequency (or what they are: an alias, a harmonic).", "",
           "| modes | Sim | motion | energy | linear momentum | angular momentum | wall (s) | linearised | spectrum's peaks |",
           "| ---: | ---: | --- | ---: | ---: | ---: | ---: | --- | --- |"]
    for r in result["rows"]:
        energy = "—" if r["energy_spread"] is None else f"{r['energy_spread']:.1e}"
        lin = ", ".join(f"{w:.2f}" for w in r["linearised"])
        found = [w for w, _, _ in r["peaks"]]  # strongest first
        peaks = ", ".join(describe(w, r["linearised"], found) for w in sorted(found))
        out.append(f"| {r['modes']} | {r['sim']} | {r['motion']} | {energy} | {r['linear_momentum_spread']:.1e} | "
                   f"{r['angular_momentum_spread']:.1e} | {r['wall_s']:.0f} | {lin} | {peaks} |")
    return "\n".join(out)


# --- stiff ---------------------------------------------------------------------------------------

def stiff_runs(chains=(20, 40), damping: float = 0.01, duration: float = 60.0) -> dict:
    """Segments chains with Kelvin-Voigt damping (flexible.damping_ratio at the bare link's first
    mode), integrator auto (which takes Radau), rtol 1e-8, atol 1e-10; what DOP853 would need."""
    from vmscap import stiff

    rows = []
    for n in chains:
        sc = scenario(1, model="segments", segments=n, damping_ratio=damping)
        dyn = sc.captured("weld")
        q0, v0 = dyn.initial_state(sc.impact("weld"))
        s = stiff.stiffness(dyn, None, 0.0, q0, v0)
        hit, dyn, t, Q, V, wall = run(sc, duration, output_step=0.01, rtol=1e-8, atol=1e-10)
        energy = np.array([dyn.tree.kinetic_energy(q, v) + dyn.tree.elastic_energy(q) for q, v in zip(Q, V)])
        rows.append({"segments": n, "fastest": s.fastest, "damping": s.damping, "method": stiff.choose(s, duration),
                     "wall_s": wall, "explicit_evaluations": stiff.explicit_evaluations(s, duration),
                     "energy_lost": float(1 - energy[-1] / energy[0]),
                     "linear_momentum_spread": spread([dyn.tree.momentum(q, v)[0] for q, v in zip(Q, V)])})
        print(rows[-1], flush=True)
    return {"duration": duration, "damping_ratio": damping, "rows": rows}


def stiff_markdown(result) -> str:
    out = [f"Segments chains, Sim 1, weld, free, {result['duration']:g} s, flexible.damping_ratio = "
           f"{result['damping_ratio']:g}, rtol 1e-8, atol 1e-10.", "",
           "| N per link | fastest mode (rad/s) | its damping ratio | integrator | wall (s) | DOP853 would need "
           "| energy lost | linear momentum spread |", "| ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: |"]
    for r in result["rows"]:
        out.append(f"| {r['segments']} | {r['fastest']:.3g} | {r['damping']:.2f} | {r['method']} | {r['wall_s']:.1f} | "
                   f"~{r['explicit_evaluations']:.1g} right-hand sides | {100 * r['energy_lost']:.1f} % | "
                   f"{r['linear_momentum_spread']:.1e} |")
    return "\n".join(out)


PARTS = {"convergence": (convergence, convergence_markdown), "conservation": (conservation, conservation_markdown),
         "stiff": (stiff_runs, stiff_markdown)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=(*PARTS, "all"), default="all")
    parser.add_argument("--out", type=Path, help="write <part>.md and <part>.json here")
    parser.add_argument("--modes", type=int, nargs="+", default=[1, 2, 3, 4], help="modes of the conservation part")
    args = parser.parse_args()
    for name in PARTS if args.part == "all" else (args.part,):
        compute, markdown = PARTS[name]
        result = compute(modes=args.modes) if name == "conservation" else compute()
        text = markdown(result)
        print(text)
        if args.out is not None:
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / f"{name}.md").write_text(text + "\n")
            (args.out / f"{name}.json").write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
