"""What flexible links do, measured on any model of them: tip deflections, the linearised elastic
frequencies, and the dominant frequencies of a simulated motion.

The same measures serve the rigid model (no deflection, no elastic frequency), the tip-lumped and
full-coupling assumed modes and the segments chain, so that they can be compared: a deflection is
read off the kinematics (where a link's end lies in the frame of its joint), not off a model's
coordinates.
"""

from __future__ import annotations

import numpy as np


def tip_deflections(body, q, joints=("q1", "q2"), end: str = "ee") -> np.ndarray:
    """Per arm link, the lateral offset (m) of its end (the next joint, the last link's `end`
    frame) in the frame of its own joint: the beam's tip deflection, 0 for a rigid link. `body` a
    `Multibody` with frames named after the joints (Pinocchio's joint frames)."""
    ends = tuple(joints[1:]) + (end,)
    out = []
    for joint, tip in zip(joints, ends):
        p_joint, R_joint = body.frame_placement(body.frame_id(joint), q)
        p_tip, _ = body.frame_placement(body.frame_id(tip), q)
        out.append((R_joint.T @ (p_tip - p_joint))[1])
    return np.array(out)


def stiffness_matrix(body) -> np.ndarray:
    """K of the springs, read off their generalized force -K q (linear in q)."""
    n = body.nv
    return -body.spring_force(np.eye(n), np.zeros((n, n)))


def elastic_frequencies(body, q, held=()) -> np.ndarray:
    """The natural frequencies (rad/s) of the motion linearised about q at rest: the positive
    eigenvalues of M^-1 K, square-rooted, with the coordinates `held` (names) fixed. The rigid
    motions (zero eigenvalues) are left out."""
    from scipy.linalg import eigh

    keep = [i for i, name in enumerate(body.coordinate_names) if name not in held]
    M = body.mass_matrix(q)[np.ix_(keep, keep)]
    K = stiffness_matrix(body)[np.ix_(keep, keep)]
    w2 = eigh(K, M, eigvals_only=True)
    scale = max(float(np.max(np.abs(w2))), 1e-300)
    return np.sqrt(w2[w2 > 1e-9 * scale])


def dominant_frequencies(t, y, count: int = 1, floor: float = 1e-3) -> np.ndarray:
    """The `count` strongest spectral peaks (rad/s) of a uniformly sampled signal y(t) (or the sum of
    the columns' power spectra), Hann-windowed, each located between bins by the parabola through
    the log-magnitudes of its bin and neighbours; peaks below `floor` of the strongest are dropped."""
    t = np.asarray(t, float)
    y = np.atleast_2d(np.asarray(y, float).T).T
    window = np.hanning(len(t))[:, None]
    power = np.sum(np.abs(np.fft.rfft((y - y.mean(axis=0)) * window, axis=0)) ** 2, axis=1)
    magnitude = np.sqrt(power)
    peaks = [k for k in range(1, len(magnitude) - 1) if magnitude[k] > magnitude[k - 1] and magnitude[k] >= magnitude[k + 1]]
    peaks = sorted(peaks, key=lambda k: -magnitude[k])
    peaks = [k for k in peaks if magnitude[k] >= floor * magnitude[peaks[0]]][:count] if peaks else []
    dt = (t[-1] - t[0]) / (len(t) - 1)
    out = []
    for k in peaks:
        a, b, c = np.log(magnitude[k - 1:k + 2])
        out.append(2 * np.pi * (k + 0.5 * (a - c) / (a - 2 * b + c)) / (len(t) * dt))
    return np.array(out)
