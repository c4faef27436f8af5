"""What an environment shows: its arm, the constraint geometry, the path or goal, through PyBullet.

``rgb_array`` renders with TinyRenderer (headless); ``human`` uses the PyBullet GUI. The pybullet backend is
drawn in its own client; the kinematic backend gets a client of its own holding a copy of the arm, posed at
each render. Camera settings come from the scenario's ``[render]`` table (keys of ``Camera``), defaulting to a
view that frames the arm and its path or goals.
"""

from __future__ import annotations

import time

import numpy as np
import pybullet as p

from .backends import connect_arm
from .render import Camera, SceneDrawing, path_polyline


def embed(axes: tuple[int, ...], values: np.ndarray) -> np.ndarray:
    """A task-space vector (m,) as a 3-D point (3,), zero in the coordinates the task leaves out."""
    out = np.zeros(3)
    out[list(axes)] = values
    return out


def build_scene(client: int, scenario, *, width: int = 480, height: int = 360) -> tuple[SceneDrawing, Camera]:
    """The drawing of ``scenario``'s constraints and path (or goal marker) in ``client``, and its camera."""
    sc = scenario
    robot = sc.robot
    look = [robot.forward(sc.q0).points]
    path_points = None
    if sc.goal is None:
        path_points = path_polyline(sc.reference)
        look.append(path_points)
    else:
        from ..control.tasks import ReachTask

        task = ReachTask(sc)
        rng = np.random.default_rng(0)
        look.append(robot.positions(rng.uniform(task.lower, task.upper, (32, robot.n)))[1].reshape(-1, 3))
    pts = np.concatenate(look)
    base = robot.base[:3, 3]
    reach = float(np.linalg.norm(pts - base, axis=1).max())
    planar = 2 not in sc.task.axes and bool(np.all(np.abs(pts[:, 2] - base[2]) < 1e-9))
    drawing = SceneDrawing(client, sc.constraints, extent=1.2 * reach, center=base, path_points=path_points,
                           goal=sc.goal is not None, planar=planar)
    default = Camera.default_for(pts, width=width, height=height)
    camera = Camera.from_config(sc.render, base=default) if sc.render else default
    return drawing, camera


class Viewer:
    """Renders ``env`` (an ``ArmEnv``); ``gui=True`` shows the PyBullet GUI instead of returning images."""

    def __init__(self, env, gui: bool = False):
        self.env, self.gui = env, gui
        self.arm = None
        if env.backend.client is not None:
            self.client, self._own = env.backend.client, False
        else:
            self.client, self.arm = connect_arm(env.scenario, gui)
            self._own = True
        self.drawing, self.camera = build_scene(self.client, env.scenario, width=env.render_size[0],
                                                 height=env.render_size[1])
        self.obstacles = None  # the PyBullet backend's client holds them already
        if self._own and env.scenario.obstacles:
            from .obstacle_bodies import ObstacleBodies

            self.obstacles = ObstacleBodies(self.client, env.scenario.obstacles)
        self._last = None

    def render(self) -> np.ndarray | None:
        env = self.env
        if self.arm is not None:
            self.arm.reset(env.joint_state()[0])
        self.drawing.update(env.elapsed_steps * env.dt)
        if self.obstacles is not None:
            self.obstacles.place(env.elapsed_steps * env.dt)
        if env.task.kind == "reach":
            self.drawing.set_goal(embed(env.point.axes, env.task.goal[0]))
        if not self.gui:
            return self.camera.capture(self.client, self.drawing)
        period = 1.0 / env.metadata["render_fps"]
        now = time.perf_counter()
        if self._last is not None and now - self._last < period:
            time.sleep(period - (now - self._last))
        self._last = time.perf_counter()
        return None

    def close(self) -> None:
        if self._own and p.isConnected(self.client):
            p.disconnect(self.client)
