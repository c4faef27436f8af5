"""The ``[task]`` table: the task point (a characteristic point of the robot, by name or index) and the axes of its
position (x, y, z; m) that the reference drives."""

from __future__ import annotations

from ..robots import SerialChain, Task
from .reader import Reader

#: what each key of [task] means: (unit, meaning); the manual's reference shows it
KEYS = {"task": {
    "point": ("-", "the task point: a characteristic point's name or index"),
    "axes": ("-", "the coordinates of its position the task drives (x, y, z; m)"),
}}


def read_task(r: Reader, robot: SerialChain) -> Task:
    point, axes = r.raw("point"), r.texts("axes")
    with r.building():
        task = Task.of(robot, point, axes)
    r.done()
    return task
