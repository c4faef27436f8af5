"""Action sources by name: ``source:NAME`` (``smgym.sources.SOURCES``) or a training run folder of
``baselines/train.py`` (``policy.pt``, weights only, and ``config.json``), each an object with SB3's ``predict``.

Used by ``smgym bench`` and ``baselines/evaluate.py``. Loading a run needs the ``rl`` extra (stable-baselines3).
"""

from __future__ import annotations

import hashlib
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np

ALGOS = ("ppo", "sac", "tqc")  # tqc: sb3-contrib's TQC (the rl extra)
SOURCE_PREFIX = "source:"


def is_source(spec: str) -> bool:
    """Whether ``spec`` names a hand-written source (``source:NAME``) rather than a run folder."""
    return spec.startswith(SOURCE_PREFIX)


def source_name(spec: str) -> str:
    """NAME of ``source:NAME``; ValueError naming the valid sources when it is unknown."""
    from .sources import SOURCES

    name = spec[len(SOURCE_PREFIX):]
    if name not in SOURCES:
        raise ValueError(f"unknown source {name!r}; valid sources are {sorted(SOURCES)}")
    return name


def run_config(run: Path) -> dict:
    """The ``config.json`` of a training run folder; ValueError when ``run`` is not one."""
    run = Path(run)
    if not (run / "policy.pt").is_file() or not (run / "config.json").is_file():
        raise ValueError(f"{run} is not a training run: it needs policy.pt and config.json (baselines/train.py)")
    meta = json.loads((run / "config.json").read_text())
    algo = meta.get("config", {}).get("algo")
    if algo not in ALGOS:
        raise ValueError(f"{run / 'config.json'}: unknown algo {algo!r}; valid algos are {list(ALGOS)}")
    return meta


def observation_kwargs(run: Path) -> dict:
    """The ``gym.make`` keywords of a run's ``env_kwargs`` that shape its observation (all but the backend, e.g.
    ``goal_conditioned``): an environment to load or evaluate the run in needs them."""
    return {k: v for k, v in run_config(run)["config"].get("env_kwargs", {}).items() if k != "backend"}


def fingerprint(run: Path) -> str:
    """The first 16 hex digits of the SHA-256 of a run's ``policy.pt``: which weights a result came from."""
    return hashlib.sha256((Path(run) / "policy.pt").read_bytes()).hexdigest()[:16]


def default_mode(spec: str) -> str:
    """The filter mode a source needs: "task" for the hand-written sources (they track the task, the filter works
    in its null space), "joint" for trained policies (they know no task)."""
    return "task" if is_source(spec) else "joint"


def load(spec: str, env: Any, **params: Any):
    """An object with SB3's ``predict`` for ``env``: ``source:NAME`` built with ``params``, or a run folder's
    weights loaded into a fresh network (``params`` must be empty). ValueError for an unknown source, a folder that
    is not a run, weights of another shape, or spaces that do not match ``env``'s (``check_spaces``)."""
    if is_source(spec):
        from .sources import SOURCES

        policy = SOURCES[source_name(spec)](env, **params)
    else:
        if params:
            raise ValueError(f"a trained policy takes no parameters, got {sorted(params)} for {spec}")
        policy = _load_run(Path(spec), env)
    check_spaces(policy, env, spec)
    return policy


def algorithm(name: str):
    """The SB3 class of an algorithm name (``ALGOS``); ValueError naming the valid ones."""
    if name not in ALGOS:
        raise ValueError(f"unknown algo {name!r}; valid algos are {list(ALGOS)}")
    if name == "tqc":
        from sb3_contrib import TQC

        return TQC
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}[name]


def policy_name(space: Any) -> str:
    """SB3's policy for an observation space: MultiInputPolicy for the Dict of ``goal_conditioned=True``."""
    import gymnasium as gym

    return "MultiInputPolicy" if isinstance(space, gym.spaces.Dict) else "MlpPolicy"


def _load_run(run: Path, env: Any):
    import torch

    torch.set_num_threads(1)  # small MLPs: threads only contend with the simulation on a small machine
    cfg = run_config(run)["config"]
    _check_run_spaces(run, cfg, env)
    algo = algorithm(cfg["algo"])
    name = policy_name(env.observation_space)
    with warnings.catch_warnings():  # training-only advice (PPO's batch size against n_steps x n_envs of 1 env)
        warnings.simplefilter("ignore", UserWarning)
        model = algo(name, env, device="cpu", **cfg.get("algo_kwargs", {}))  # (no replay buffer is needed to act)
    try:
        model.policy.load_state_dict(torch.load(run / "policy.pt", weights_only=True))
    except Exception as e:  # a corrupt file, or weights of another network shape
        raise ValueError(f"{run / 'policy.pt'} cannot be loaded into a {cfg['algo']} policy for "
                         f"{env.unwrapped.spec.id if env.unwrapped.spec else env}: {str(e).splitlines()[0]}") from None
    return model


def _check_run_spaces(run: Path, cfg: dict, env: Any) -> None:
    """A run trained on another environment id whose spaces differ is refused before the network is built."""
    space = env.observation_space
    trained = cfg.get("env")
    here = env.unwrapped.spec.id if env.unwrapped.spec is not None else None
    if trained != here:
        import gymnasium as gym

        import smgym  # noqa: F401  (registers the ids)

        other = gym.make(trained, **cfg.get("env_kwargs", {}))
        try:
            obs, act = other.observation_space.shape, other.action_space.shape
            if obs != space.shape or act != env.action_space.shape:
                raise ValueError(f"the policy {run} was trained on {trained} (observations {obs}, actions {act}); "
                                 f"{here} has observations {space.shape} and actions {env.action_space.shape}")
        finally:
            other.close()


def check_spaces(policy: Any, env: Any, what: str = "the policy") -> None:
    """The policy's action and observation spaces must be the environment's (checked before the first step)."""
    for name in ("action_space", "observation_space"):
        mine, theirs = getattr(policy, name, None), getattr(env, name)
        if mine is None:
            continue
        if not hasattr(mine, "low") or not hasattr(theirs, "low"):  # Dict (goal-conditioned): equal as spaces
            differ = mine != theirs
        else:
            differ = (mine.shape != theirs.shape or not np.allclose(mine.low, theirs.low)
                      or not np.allclose(mine.high, theirs.high))
        if differ:
            raise ValueError(f"{what}: its {name} {mine} does not match the environment's {theirs}")
