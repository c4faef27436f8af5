"""The ``[[constraints]]`` of kind ``distance`` (robot link shapes against obstacles) and ``self_collision`` (link
shapes against each other): sigma = (d_safe - d) / scale, with d_safe, influence and scale in m, the links and
obstacles by name, and for self_collision the ignored pairs and the count of sampled configurations."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..constraints import Distance
from .reader import Reader, wrapped

#: what each key of a distance or self_collision constraint means: (unit, meaning); the manual's reference shows it
KEYS = {"constraints[]": {
    "d_safe": ("m", "the clearance kept: sigma = (d_safe - d) / scale"),
    "influence": ("m", "the distance beyond which a pair is inactive (> d_safe)"),
    "scale": ("m", "the distance sigma = 1 stands for"),
    "links": ("-", "the robot's link shapes (default all)"),
    "obstacles": ("-", "distance: the obstacles by name (default all that collide)"),
    "ignore": ("-", "self_collision: link pairs left out, besides neighbours and pairs always in contact"),
    "samples": ("-", "self_collision: configurations sampled to find pairs that always touch"),
}}


class Geometry:
    """What the distance kinds of one scenario share: the robot's link shapes (``smgym.geometry.links``: a URDF
    robot's collisions, its fixed_joints held; capsules of [robot] link_radius for the model arms), made when first
    asked for, and the obstacles."""

    def __init__(self, robot, urdf, robot_table: Mapping, fixed: Mapping, link_radius: float | None, obstacles: list):
        self.robot, self.urdf, self.table, self.fixed = robot, urdf, robot_table, fixed
        self.link_radius, self.obstacles = link_radius, obstacles
        self._links = None

    def links(self):
        if self._links is None:
            from ..geometry.links import for_robot

            self._links = for_robot(self.robot, self.urdf, self.table.get("base_link"), self.table.get("tip_link"),
                                    self.fixed, self.link_radius, self.table.get("link_shapes", "collisions"))
        return self._links


def read_distance(r: Reader, kind: str, geometry: Geometry, names, K):
    """A distance (link, obstacle) or self_collision (link, link) kind: sigma = (d_safe - d) / scale."""
    links = geometry.links()
    shape_names = [s.name for s in links]
    d_safe = r.num("d_safe", 0.02, ge=0)
    influence = r.num("influence", max(0.1, 2 * d_safe + 0.05), gt=0)
    scale = r.num("scale", 1.0, gt=0)
    chosen = r.texts("links", None) or shape_names
    unknown = sorted(set(chosen) - set(shape_names))
    if unknown:
        raise r.err("links", f"unknown link shapes {unknown}; the robot's are {shape_names}")
    if kind == "distance":
        obstacle_names = [o.name for o in geometry.obstacles]
        others = r.texts("obstacles", None) or obstacle_names
        unknown = sorted(set(others) - set(obstacle_names))
        if unknown or not others:
            raise r.err("obstacles", f"unknown obstacles {unknown}; the scenario's are {obstacle_names}")
        pairs = [(a, b) for b in others for a in chosen]
    else:
        from ..geometry.links import self_pairs

        ignore = [tuple(p) for p in r.raw("ignore", [])]
        samples = int(r.num("samples", 200, ge=1, integer=True))
        q = _samples(geometry.robot, samples)
        with r.building("ignore"):
            index = self_pairs(geometry.robot, links, q, ignore=ignore)
        keep = set(chosen)
        pairs = [(links[i].name, links[j].name) for i, j in index if links[i].name in keep and links[j].name in keep]
    with wrapped(f"{r.file}: {r.where} ({kind})"):
        return Distance(links, geometry.obstacles, pairs, d_safe=d_safe, influence=influence, scale=scale,
                        names=names, K=K)


def _samples(robot, count: int) -> np.ndarray:
    """``count`` configurations (count, n) for the self-collision pair check: the zero pose first, then seeded draws
    within the joint limits (+-pi where a joint has none)."""
    lim = robot.limits
    lo = np.where(np.isfinite(lim.lower), lim.lower, -math.pi)
    hi = np.where(np.isfinite(lim.upper), lim.upper, math.pi)
    q = np.random.default_rng(0).uniform(lo, hi, (count, robot.n))
    q[0] = np.clip(0.0, lo, hi)
    return q
