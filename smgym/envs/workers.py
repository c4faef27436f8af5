"""``WorkerVectorEnv``: an ``ArmVectorEnv`` of N robots split over K processes, one per core, for the worlds whose
period is bound by a single thread (PyBullet: its step holds the interpreter's lock, so one process steps one core).

Each worker process holds an ``ArmVectorEnv`` of its share of the robots (robots ``start .. start + size``, seeded
``seed + start + j`` as robot ``start + j`` of one big env would be) and runs whole agent steps: frame_skip control
periods of its robots, with the batched filter in between, in one PyBullet client (``PyBulletBatch``). The main
process sends the actions and merges what comes back: observations, rewards, terminations and truncations by robot,
``info`` key by key (the filter's diagnostics too), so robot i behaves as robot i of ``ArmVectorEnv`` does.
``gym.make_vec(id, N, backend="pybullet")`` makes one with a worker per core (``workers=``).
"""

from __future__ import annotations

import multiprocessing as mp
from typing import Any

import gymnasium as gym
import numpy as np


def _serve(conn, scenario: str, robots: int, start: int, kwargs: dict) -> None:
    """A worker: an ``ArmVectorEnv`` of ``robots`` robots answering ``(command, payload)`` messages until "close"."""
    from .vector_env import ArmVectorEnv

    try:
        env = ArmVectorEnv(scenario, robots, **kwargs)
    except BaseException as e:  # told to the main process, which raises it
        conn.send(("error", e))
        conn.close()
        return
    conn.send(("ready", (env.single_observation_space, env.single_action_space, env.observation_layout,
                         env.n, env.N, env.m, env.dt, env.frame_skip, env.max_steps, env.constraint_names)))
    while True:
        command, payload = conn.recv()
        try:
            if command == "reset":
                seed, options = payload
                out = env.reset(seed=seed, options=options)
            elif command == "step":
                out = env.step(payload)
            elif command == "close":
                env.close()
                conn.send(("ok", None))
                return
            else:
                raise ValueError(f"unknown command {command!r}")
            conn.send(("ok", out))
        except BaseException as e:
            conn.send(("error", e))


def _merge(parts: list, sizes: list[int]):
    """Join the workers' arrays robot by robot (dicts key by key, recursively). A key some workers lack (the
    SameStep autoreset's ``final_obs`` and ``final_info`` where none of their robots ended) is filled for them as
    Gymnasium's vector envs mark it absent: a False mask, None observations, the worker's own info."""
    first = next((p for p in parts if p is not None), None)
    if isinstance(first, dict):
        keys = list(dict.fromkeys(k for p in parts for k in p))
        return {k: _merge([p.get(k, _absent(k, p, n)) for p, n in zip(parts, sizes)], sizes) for k in keys}
    if isinstance(first, np.ndarray):
        return np.concatenate(parts) if first.ndim else np.array([p for p in parts])
    return first  # the same in every worker (a filter's name)


def _absent(key: str, info: dict, size: int):
    if key.startswith("_"):
        return np.zeros(size, dtype=bool)
    if key == "final_obs":
        return np.full(size, None, dtype=object)
    return {k: v for k, v in info.items() if not k.startswith(("final", "_final"))}  # final_info


class WorkerVectorEnv(gym.vector.VectorEnv):
    """N robots of ``scenario`` as ``ArmVectorEnv`` shares in ``workers`` processes (module docstring).

    Args:
        scenario: a scenario name or path; num_envs: N; workers: processes (at most N).
        **kwargs: ``ArmVectorEnv``'s keywords (backend, filter, filter_params, actuation, faults, autoreset_mode, ...).
    """

    metadata = {"render_modes": []}

    def __init__(self, scenario: str, num_envs: int, workers: int, **kwargs: Any):
        if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
            raise ValueError(f"workers must be a positive integer, got {workers!r}")
        self.num_envs = int(num_envs)
        K = min(int(workers), self.num_envs)
        sizes = [self.num_envs // K + (w < self.num_envs % K) for w in range(K)]
        self._starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(int)
        self._sizes = sizes
        ctx = mp.get_context("spawn")
        self._conns, self._procs = [], []
        try:
            for start, size in zip(self._starts, sizes):
                parent, child = ctx.Pipe()
                proc = ctx.Process(target=_serve, args=(child, scenario, size, int(start), kwargs), daemon=True)
                proc.start()
                child.close()
                self._conns.append(parent)
                self._procs.append(proc)
            answers = [self._receive(c) for c in self._conns]
        except BaseException:
            self._shutdown()
            raise
        (obs_space, act_space, layout, self.n, self.N, self.m, self.dt, self.frame_skip, self.max_steps,
         self.constraint_names) = answers[0]
        self.workers = K
        self.single_observation_space, self.single_action_space = obs_space, act_space
        self.observation_space = gym.vector.utils.batch_space(obs_space, self.num_envs)
        self.action_space = gym.vector.utils.batch_space(act_space, self.num_envs)
        self.observation_layout = layout
        self.autoreset_mode = gym.vector.AutoresetMode(kwargs.get("autoreset_mode", gym.vector.AutoresetMode.NEXT_STEP))
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.render_mode = None

    def _receive(self, conn):
        try:
            status, payload = conn.recv()
        except EOFError:
            raise RuntimeError("a worker process of the vector env ended without answering (see its error above)") \
                from None
        if status == "error":
            raise payload
        return payload

    def _all(self, messages: list) -> list:
        for conn, msg in zip(self._conns, messages):
            conn.send(msg)
        return [self._receive(c) for c in self._conns]  # (every worker answers, then the first error raises)

    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        from .vector_env import robot_seeds

        seeds = robot_seeds(seed, self.num_envs)
        messages = []
        for start, size in zip(self._starts, self._sizes):
            opts = None if options is None else dict(options)
            if opts and "reset_mask" in opts:
                opts["reset_mask"] = np.asarray(opts["reset_mask"], dtype=bool)[start:start + size]
            if opts and "q0" in opts and np.ndim(opts["q0"]) == 2:
                opts["q0"] = np.asarray(opts["q0"])[start:start + size]
            messages.append(("reset", (seeds[start:start + size], opts)))
        parts = self._all(messages)
        return np.concatenate([p[0] for p in parts]), _merge([p[1] for p in parts], self._sizes)

    def step(self, actions):
        a = np.asarray(actions, dtype=float)
        if a.shape != (self.num_envs, self.n):
            raise ValueError(f"actions must have shape ({self.num_envs}, {self.n}), got {np.shape(actions)}")
        parts = self._all([("step", a[s:s + k]) for s, k in zip(self._starts, self._sizes)])
        obs, reward, term, trunc = (np.concatenate([p[i] for p in parts]) for i in range(4))
        return obs, reward, term, trunc, _merge([p[4] for p in parts], self._sizes)

    def _shutdown(self) -> None:
        for conn in self._conns:
            try:
                conn.send(("close", None))
                conn.recv()
            except (OSError, EOFError):
                pass
        for proc in self._procs:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.terminate()
        self._conns, self._procs = [], []

    def close(self, **kwargs) -> None:
        self._shutdown()
        super().close(**kwargs)
