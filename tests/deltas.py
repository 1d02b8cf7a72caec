"""Random-geometry deltas: the built-in ``delta3`` with every leg's hip position and angle, thigh,
rod and effector attachment perturbed (seeded), so that checks of the delta's speed and correctness
do not rest on the built-in's 120-degree symmetry and its exactly equal legs."""

from __future__ import annotations

import math
import os

import numpy as np
import yaml

DELTA3 = os.path.join(os.path.dirname(__file__), "..", "hapticgen", "devices", "delta3.yaml")
#: The built-in's constants (delta3.yaml): hip offsets r, s; thigh a; rod b + d + e; effector offsets c, f.
R_HIP, S_HIP, A_THIGH, ROD, C_EFF, F_EFF = 0.037233758, -0.027330909, 0.06, 0.125, 0.014, -0.025
PHI = (7 * math.pi / 12, -math.pi / 12, -3 * math.pi / 4)


def _rz(phi: float, u: float, v: float) -> list:
    """``Rz(phi) (u, v, 0)`` as a list of floats."""
    return [u * math.cos(phi) - v * math.sin(phi), u * math.sin(phi) + v * math.cos(phi), 0.0]


def random_delta(seed: int, length: float = 0.06, angle: float = 0.08, digits: int | None = 5) -> dict:
    """The YAML data of a delta whose legs differ: each length times ``U(1 - length, 1 + length)``,
    each leg angle ``phi_i`` plus ``U(-angle, angle)`` rad.  Masses, workspace and assembly guess
    are the built-in's (the guess is refined by the loop solver).

    ``digits``: decimals kept of every length [m] and angle [rad] (5: 0.01 mm and 1e-5 rad, a drawing's
    precision); ``None`` keeps the full doubles, whose 17-digit rationals make the exact derivation's
    coefficients, and its time, grow (docs/derivation.md).
    """
    rng = np.random.default_rng(seed)

    def rounded(x: float) -> float:
        return float(x) if digits is None else round(float(x), digits)
    with open(DELTA3) as fh:
        data = yaml.safe_load(fh)
    data["name"] = f"delta_random{seed}"
    data["description"] = (f"delta3 with perturbed legs (seed {seed}, lengths +-{length:g}, angles +-{angle:g} rad); "
                           "tests/deltas.py")
    joints = {j["name"]: j for j in data["joints"]}
    links = {link["name"]: link for link in data["links"]}
    loops = {loop["name"]: loop for loop in data["loops"]}

    def scale(x: float) -> float:
        return rounded(x * rng.uniform(1 - length, 1 + length))

    for i, phi0 in enumerate(PHI):
        phi = rounded(phi0 + rng.uniform(-angle, angle))
        a, rod = scale(A_THIGH), scale(ROD)
        joints[f"hip{i}"]["rpy"] = [0, 0, phi]
        joints[f"hip{i}"]["xyz"] = [rounded(v) for v in _rz(phi, scale(R_HIP), scale(S_HIP))]
        joints[f"kb{i}"]["xyz"] = [a, 0, 0]
        links[f"thigh{i}"]["com"] = [rounded(a / 2), 0, 0]
        links[f"shin{i}"]["com"] = [rounded(rod / 2), 0, 0]
        loops[f"leg{i}"]["a"]["point"] = [rod, 0, 0]
        loops[f"leg{i}"]["b"]["point"] = [rounded(v) for v in _rz(phi, scale(C_EFF), scale(F_EFF))]
    return data


def write_random_delta(directory: str, seed: int, **kwargs) -> str:
    """Write :func:`random_delta` to ``directory/delta_random<seed>.yaml``; returns the path."""
    path = os.path.join(directory, f"delta_random{seed}.yaml")
    with open(path, "w") as fh:
        yaml.safe_dump(random_delta(seed, **kwargs), fh, sort_keys=False)
    return path
