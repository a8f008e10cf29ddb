"""Adversarial actuator policies: they walk a secondary stroke or a magnet gap towards its
limit (slow ramps, full-scale biases, stroke pumping), for the reward contract's test
(``tests/envs/test_task.py``: ending early never pays) and the action-limit study
(``action_limits.py``)."""

from __future__ import annotations

import numpy as np

#: actuator patterns: each channel alone, and the groups that drive one carbody mode
#: (bounce, roll, pitch on the vertical channels; sway and yaw on the lateral ones)
PATTERNS: dict[str, tuple[float, ...]] = {
    **{f"ch{c}": tuple(float(c == k) for k in range(6)) for c in range(6)},
    "bounce": (1, 1, 1, 1, 0, 0), "roll": (1, -1, 1, -1, 0, 0),
    "pitch": (1, 1, -1, -1, 0, 0), "sway": (0, 0, 0, 0, 1, 1), "yaw": (0, 0, 0, 0, 1, -1),
}


def adversaries(n_steps: int, hz: float) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
    """Policies that walk a stroke or a gap towards its limit, for every pattern: slow
    ramps (0 to full scale in 4 s) and constant full-scale biases, both signs, and stroke
    pumping (full force along the pattern's stroke rate: negative damping)."""
    out = []
    ramp = np.minimum(np.arange(1, n_steps + 1) / (4.0 * hz), 1.0)
    for name, pat in PATTERNS.items():
        vec = np.array(pat, dtype=float)
        for sign in (1.0, -1.0):
            out.append((f"ramp {name} {sign:+g}", "ramp", sign * vec, ramp))
            out.append((f"bias {name} {sign:+g}", "bias", sign * vec, ramp))
        out.append((f"pump {name}", "pump", vec, ramp))
    return out


def adversary_actions(advs: list[tuple[str, str, np.ndarray, np.ndarray]], k: int,
                       rate: np.ndarray) -> np.ndarray:
    """Step ``k``'s actions (1 + len(advs), 6): row 0 passive, then each adversary, the
    pumping ones from the last step's stroke change ``rate``."""
    a = np.zeros((1 + len(advs), 6))
    for i, (_, kind, vec, ramp) in enumerate(advs, start=1):
        if kind == "ramp":
            a[i] = vec * ramp[k]
        elif kind == "bias":
            a[i] = vec
        else:  # the pattern's stroke rate, projected: push along it
            a[i] = vec * (np.sign(vec @ rate[i]) if k > 1 else 1.0)
    return a
