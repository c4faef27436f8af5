"""A scenario's obstacles (``smgym.geometry.obstacles``) as PyBullet bodies: fixed collision shapes (mass 0), moved
with their motion when they move, so that PyBullet's own contacts are an independent check of the distance rows and
the obstacles show in camera images."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

OBSTACLE_RGBA = (0.55, 0.45, 0.35, 1.0)


def _shape_args(shape) -> dict:
    """createCollisionShape / createVisualShape keywords for a ``smgym.geometry`` shape."""
    import pybullet as p

    kind = shape.kind
    if kind == "sphere":
        return {"shapeType": p.GEOM_SPHERE, "radius": shape.r}
    if kind == "box":
        return {"shapeType": p.GEOM_BOX, "halfExtents": [0.5 * v for v in shape.size]}
    if kind in ("cylinder", "capsule"):
        return {"shapeType": p.GEOM_CYLINDER if kind == "cylinder" else p.GEOM_CAPSULE, "radius": shape.r,
                "height": shape.length}
    return {"shapeType": p.GEOM_MESH, "vertices": shape.vertices.tolist(), "indices": shape.faces.ravel().tolist()}


def _pose_args(T: np.ndarray) -> tuple[list, tuple]:
    from .bullet_arm import quaternion_xyzw

    return [float(v) for v in T[:3, 3]], quaternion_xyzw(T[:3, :3])


class ObstacleBodies:
    """Obstacles in a PyBullet client.

    Args:
        client: the PyBullet client id.
        obstacles: the scenario's obstacles (name, shape, motion).

    Attributes:
        bodies: PyBullet body ids, one per obstacle, in order.
    """

    def __init__(self, client: int, obstacles: Sequence):
        import pybullet as p

        self.client, self.obstacles = int(client), tuple(obstacles)
        self.bodies: list[int] = []
        for o in self.obstacles:
            args = _shape_args(o.shape)
            col_args = dict(args)
            if args["shapeType"] == p.GEOM_MESH:  # a collision mesh from vertices is their convex hull
                col_args.pop("indices")
            col = p.createCollisionShape(**col_args, physicsClientId=self.client) if o.collide else -1
            vis_args = {("length" if k == "height" else k): v for k, v in args.items()}
            vis = p.createVisualShape(**vis_args, rgbaColor=OBSTACLE_RGBA, physicsClientId=self.client)
            pos, orn = _pose_args(o.motion.pose(0.0))
            self.bodies.append(p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=col,
                                                 baseVisualShapeIndex=vis, basePosition=pos, baseOrientation=orn,
                                                 physicsClientId=self.client))
        self._moving = [(b, o.motion) for b, o in zip(self.bodies, self.obstacles) if o.moving]

    def place(self, t: float) -> None:
        """Move the moving obstacles to their poses at time ``t`` (s)."""
        import pybullet as p

        for body, motion in self._moving:
            pos, orn = _pose_args(motion.pose(t))
            p.resetBasePositionAndOrientation(body, pos, orn, physicsClientId=self.client)

    def contacts(self, arm: int) -> list[tuple[str, int, float]]:
        """PyBullet's contact points between the arm body ``arm`` and each colliding obstacle: (obstacle name, arm link,
        contact distance m (< 0: penetration)), after the last physics step."""
        import pybullet as p

        out = []
        for o, body in zip(self.obstacles, self.bodies):
            if not o.collide:
                continue
            name = o.name
            for c in p.getContactPoints(bodyA=arm, bodyB=body, physicsClientId=self.client):
                out.append((name, int(c[3]), float(c[8])))
        return out
