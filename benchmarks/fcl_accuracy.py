"""How far python-fcl's distances from the robots' convex link hulls are from the closed form, separated pairs.

For iiwa-track and panda-reach: at 20 random configurations, 15 probe spheres scattered (sigma 15 cm) about each
link shape's middle; ``smgym.geometry.signed_distance`` (python-fcl's unsigned query for separated pairs, GJK on
convex hulls) against the closed-form distance of ``tests/test_links.py`` (the hull by its triangles). Prints the
worst and 99th-percentile |error| and the worst over-estimate (the unsafe side), in m.

    .venv/bin/python benchmarks/fcl_accuracy.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_links import PROBE, exact_distance  # noqa: E402  (the closed form the tests use)

from smgym import scenario  # noqa: E402
from smgym.geometry import Body, Sphere, signed_distance  # noqa: E402
from smgym.geometry.links import for_scenario  # noqa: E402
from smgym.robots.transforms import translation  # noqa: E402


def main() -> None:
    for name in ("iiwa-track", "panda-reach"):
        sc = scenario.load(name)
        shapes = for_scenario(sc)
        rng = np.random.default_rng(0)
        lim = sc.robot.limits
        errs = []
        for _ in range(20):
            kin = sc.robot.forward(rng.uniform(np.maximum(lim.lower, -3.0), np.minimum(lim.upper, 3.0)))
            for s in shapes:
                T = kin.frames[s.link] @ s.offset
                mid = T[:3, 3] + T[:3, :3] @ (0.5 * (s.shape.vertices.min(0) + s.shape.vertices.max(0)))
                for _ in range(15):
                    x = mid + rng.normal(size=3) * 0.15
                    exact = exact_distance(s, T, x)
                    if exact > 0.0:
                        errs.append(signed_distance(Body(s.shape, T), Body(Sphere(PROBE), translation(*x)))[0] - exact)
        e = np.array(errs)
        print(f"{name}: {e.size} separated pairs, max |error| {np.abs(e).max():.2e} m, 99th percentile "
              f"{np.percentile(np.abs(e), 99):.2e} m, worst over-estimate {e.max():.2e} m")


if __name__ == "__main__":
    main()
