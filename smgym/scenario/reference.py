"""The ``[reference]`` and ``[controller]`` tables of a tracking scenario: the reference path (a kind of
``smgym.control.PATHS`` and its parameters, m and rad) and the kinematic controller of eq. (53) (Kp_max in 1/s,
lambda_dot_max in rad/s of the path parameter)."""

from __future__ import annotations

from ..control import PATHS, KinematicController
from ..control.paths import Path as RefPath
from .reader import Reader

#: what each key of [reference] and [controller] means: (unit, meaning); the manual's reference shows it
KEYS = {
    "reference": {
        "path": ("-", "the path's kind (``smgym.control.PATHS``)"),
        "center": ("m", "the figure's centre"),
        "radius": ("m", "the figure's or the helix's radius"),
        "lambda_end": ("rad", "the path parameter at the end"),
        "axis1": ("m", "tilted_figure_eight: the first half-axis (3,)"),
        "axis2": ("m", "tilted_figure_eight: the second half-axis (3,)"),
        "origin": ("m", "modified_helix: the start (3,)"),
        "descent": ("m", "modified_helix: the drop over the path"),
    },
    "controller": {
        "Kp_max": ("1/s", "the position gain of eq. (53)"),
        "lambda_dot_max": ("rad/s", "the path parameter's full rate"),
    },
}


def read_reference(r: Reader) -> RefPath:
    kind = r.text("path", choices=tuple(PATHS))
    cls = PATHS[kind]
    args = {}
    for key, size in cls.params.items():
        gt = 0 if key in cls.positive else None
        args[key] = r.vec(key, size, gt=gt) if size else r.num(key, gt=gt)
    with r.building():
        ref = cls(**args)
    r.done()
    return ref


def read_controller(r: Reader) -> KinematicController:
    Kp_max, lambda_dot_max = r.num("Kp_max", gt=0), r.num("lambda_dot_max", gt=0)
    with r.building():
        controller = KinematicController(Kp_max, lambda_dot_max)
    r.done()
    return controller
