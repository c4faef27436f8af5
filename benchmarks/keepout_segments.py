"""Iiwa-Track's keep-out sphere against points and against link segments (issue 11): how far the arm's axis dips.

``iiwa-track`` keeps five characteristic points of the upper arm and forearm out of the sphere (eq. 56, Sec. 4.5);
``iiwa-track-capsules`` keeps the whole segments out (distance rows against a sphere obstacle, the links as 1 mm
capsules about the chain's axis). For each, the case study's run with the sliding-mode filter (kinematic, as
``smgym run``): the deepest point of the three segments (joint 3's origin to the wrist) inside the sphere (mm;
< 0 is outside), from the trajectory at every sample, with the tracking error (rms and max, mm), the run's
duration and whether the path was finished.

    .venv/bin/python benchmarks/keepout_segments.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from smgym import casestudy, scenario

OUT = Path(__file__).parent / "results" / "keepout_segments.md"
CENTRE, RADIUS = np.array([0.338, 0.139, 0.542]), 0.12  # iiwa-track's sphere (both scenarios)


def dip(sc, q: np.ndarray, samples: int = 201) -> float:
    """The largest depth (m) inside the sphere of any point of the segments from joint 3's origin to joint 6's
    (the upper arm and the forearm), over the configurations ``q`` (T, n)."""
    frames, _ = sc.robot.positions(q)  # (T, n + 1, 4, 4)
    origins = frames[:, 3:7, :3, 3]  # joint 3..6 origins (T, 4, 3)
    s = np.linspace(0.0, 1.0, samples)[:, None]
    worst = -np.inf
    for k in range(3):
        a, b = origins[:, k], origins[:, k + 1]
        pts = a[:, None] + s[None] * (b - a)[:, None]  # (T, samples, 3)
        worst = max(worst, float((RADIUS - np.linalg.norm(pts - CENTRE, axis=2)).max()))
    return worst


def main() -> None:
    lines = ["`.venv/bin/python benchmarks/keepout_segments.py`", "",
             "Iiwa-Track's keep-out sphere (R = 0.12 m), sliding-mode filter, kinematic case-study run:", "",
             "| scenario | keep-out rows | deepest axis point inside the sphere (mm) | tracking rms / max (mm) | "
             "duration (s) | finished |", "|---|---|---|---|---|---|"]
    for name, rows in (("iiwa-track", "5 points (eq. 56)"), ("iiwa-track-capsules", "3 segments (distance rows)")):
        sc = scenario.load(name)
        tr = casestudy.run(sc)
        err = np.linalg.norm(tr.p - tr.p_ref, axis=1) * 1e3
        lines.append(f"| {name} | {rows} | {dip(sc, tr.q) * 1e3:.2f} | {np.sqrt((err ** 2).mean()):.2f} / "
                     f"{err.max():.2f} | {tr.t[-1]:.3f} | {tr.lam[-1] >= sc.reference.lambda_end - 1e-9} |")
        print(lines[-1], flush=True)
    OUT.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
