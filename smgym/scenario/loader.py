"""The scenario file as a whole: its top-level keys (name, title, description), each table handed to its reader,
and ``load`` (a file by name or path, overrides applied)."""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from .constraints import read_constraints
from .display import read_plot, read_render
from .distance import Geometry
from .env import read_env
from .errors import ScenarioError, UnknownKeys, UnknownSetting
from .files import locate, read
from .goal import read_goal
from .model import Scenario
from .obstacles import read_obstacles
from .overrides import ALIASES, apply_overrides, parse_overrides, valid_keys
from .reader import Reader
from .reference import read_controller, read_reference
from .resolution import read_resolution
from .robot import read_robot
from .simulation import read_simulation
from .supervisor import read_supervisor
from .task import read_task

#: what each key of a scenario file's top level means: (unit, meaning); the manual's reference shows it
KEYS = {"scenario": {
    "name": ("-", "the scenario's name (default: the file's stem)"),
    "title": ("-", "a one-line title (default: the name)"),
    "description": ("-", "a longer description"),
    "robot": ("table", "the arm: ``[robot]``"),
    "task": ("table", "the task point and axes: ``[task]``"),
    "simulation": ("table", "the control period, q0 and the run's length: ``[simulation]``"),
    "supervisor": ("table", "the sliding-mode supervisor's parameters: ``[supervisor]``"),
    "constraints": ("array of tables", "the constraints sigma(q, t) <= 0: ``[[constraints]]``"),
    "obstacles": ("array of tables", "bodies in the workspace: ``[[obstacles]]``"),
    "goal": ("table", "reach tasks: where goals are drawn, ``[goal]``"),
    "reference": ("table", "tracking tasks: the reference path, ``[reference]``"),
    "controller": ("table", "tracking tasks: the kinematic controller of eq. (53), ``[controller]``"),
    "env": ("table", "how a Gymnasium environment runs it: ``[env]``"),
    "render": ("table", "the camera of renders and GIFs (``smgym.envs.render.Camera``; m and degrees)"),
    "resolution": ("table", "how the Jacobians are inverted: ``[resolution]``"),
    "plot": ("table", "the case-study figures' options: ``[plot]``"),
}}


def load(name_or_path: str | os.PathLike, overrides: Mapping[str, object] | Iterable[str] | None = None) -> Scenario:
    """Load a scenario by name or path; ``overrides`` are dotted keys ("supervisor.u_plus") or KEY=VALUE.

    An override of the initial configuration (``q0``) drops the file's ``ep0`` check, which ties the paper's
    e_p(0) to the file's own q0; ``Scenario.notes`` says so.
    """
    file = locate(name_or_path)
    raw = read(file)
    notes = []
    if not overrides:
        return build(raw, file, notes)
    pairs = parse_overrides(overrides)
    given = raw
    raw = apply_overrides(raw, pairs, str(file), new_keys=True)
    dotted = {ALIASES.get(k, k): k for k in pairs}
    sim = raw.get("simulation")
    if "simulation.q0" in dotted and "simulation.ep0" not in dotted and isinstance(sim, dict) and "ep0" in sim:
        del sim["ep0"]
        sim.pop("ep0_tolerance", None)
        notes.append("simulation.q0 is overridden, so the file's ep0 check (the paper's e_p(0) for its own q0) "
                     "is dropped")
    try:
        return build(raw, file, notes)
    except UnknownKeys as e:  # an override added a key the loader does not read: name it as the user gave it
        for key in e.keys:
            if key in dotted:
                raise UnknownSetting(f"{file}: --set {dotted[key]}: unknown key; valid keys are "
                                     f"{sorted(set(e.valid) | set(valid_keys(given)))}", dotted[key]) from None
        raise


def build(raw: dict, file: Path, notes: Iterable[str] = ()) -> Scenario:
    """Build a scenario from its parsed TOML ``raw``."""
    fname = str(file)
    top = Reader(raw, "scenario", fname)
    name = top.text("name", file.stem)
    title = top.text("title", name)
    top.text("description", "")
    robot, urdf, fixed, link_radius = read_robot(Reader(top.raw("robot"), "robot", fname), file)
    task = read_task(Reader(top.raw("task"), "task", fname), robot)
    sim = read_simulation(Reader(top.raw("simulation"), "simulation", fname), robot.n, task.m)
    params, default_K = read_supervisor(Reader(top.raw("supervisor"), "supervisor", fname), sim.Ts)

    entries = top.raw("constraints")
    if not isinstance(entries, list):
        raise ScenarioError(f"{fname}: constraints must be an array of tables ([[constraints]])")
    obstacles = read_obstacles(top.raw("obstacles", []), file)
    geometry = Geometry(robot, urdf, top.raw("robot"), fixed, link_radius, obstacles)
    cset = read_constraints(entries, file, robot, geometry, default_K)

    goal = read_goal(Reader(top.raw("goal"), "goal", fname), robot.n, task.m) if top.has("goal") else None
    reference = controller = None
    if goal is None or top.has("reference"):  # a tracking scenario (a reach scenario may have neither)
        ref_r = Reader(top.raw("reference"), "reference", fname)
        reference = read_reference(ref_r)
        if reference.m != task.m:
            raise ref_r.err("path", f"the path has {reference.m} coordinates but the task has {task.m}")
        controller = read_controller(Reader(top.raw("controller"), "controller", fname))
    env = read_env(Reader(top.raw("env", {}), "env", fname))
    render = read_render(top.raw("render", {}), fname)
    resolver = read_resolution(Reader(top.raw("resolution", {}), "resolution", fname), robot.n)
    plot = read_plot(Reader(top.raw("plot", {}), "plot", fname), robot)
    top.done()

    sc = Scenario(name, title, file, raw, robot, task, cset, reference, controller, resolver, params, sim.q0, sim.ep0,
                  sim.t_max, plot, env, goal, render, urdf, fixed, list(notes), link_radius, tuple(obstacles))
    if sim.ep0 is not None:
        implied = sc.initial_error()
        if np.max(np.abs(implied - sim.ep0)) > sim.ep0_tolerance:
            raise ScenarioError(
                f"{fname}: simulation.ep0 = {sim.ep0.tolist()} disagrees with q0: p_ref(0) - p(q0) = "
                f"{np.round(implied, 6).tolist()} (tolerance {sim.ep0_tolerance}); an override of q0 drops this check"
            )
    return sc
