"""Overrides of a scenario's keys (``smgym run --set``, ``load(..., overrides)``): dotted keys
("supervisor.u_plus", "constraints.0.K") or the short aliases ("u_plus", "Ts", "q0"), each KEY=VALUE with a TOML
value, in the units of the table the key belongs to."""

from __future__ import annotations

import copy
import os
from collections.abc import Iterable, Mapping

from .errors import ScenarioError, UnknownSetting
from .files import locate, read, tomllib

ALIASES = {
    "K": "supervisor.K", "alpha": "supervisor.alpha", "u_plus": "supervisor.u_plus",
    "alpha_ar": "supervisor.alpha_ar", "law": "supervisor.law", "block_time": "supervisor.block_time",
    "block_violation": "supervisor.block_violation", "initial": "supervisor.initial", "variant": "supervisor.variant",
    "non_transversal": "supervisor.non_transversal", "yield_tol": "supervisor.yield_tol",
    "Kp_max": "controller.Kp_max", "lambda_dot_max": "controller.lambda_dot_max", "Ts": "simulation.Ts",
    "t_max": "simulation.t_max", "q0": "simulation.q0", "control_dt": "simulation.Ts",
    "frame_skip": "env.frame_skip", "q0_noise": "env.q0_noise", "success_tolerance": "env.success_tolerance",
}


def parse_value(text: str) -> object:
    """A --set value: any TOML value (number, string, array), else the text itself."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_overrides(overrides: Mapping[str, object] | Iterable[str]) -> dict[str, object]:
    """Overrides as a dict key -> value: a mapping as it is, or KEY=VALUE strings parsed by ``parse_value``."""
    if isinstance(overrides, Mapping):
        return dict(overrides)
    pairs = {}
    for item in overrides:
        if "=" not in item:
            raise ScenarioError(f"--set expects KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        pairs[k.strip()] = parse_value(v.strip())
    return pairs


def apply_overrides(raw: dict, overrides: Mapping[str, object] | Iterable[str], file: str = "scenario", *,
                    new_keys: bool = False) -> dict:
    """A copy of ``raw`` with dotted keys replaced. Keys must exist in the file or be a known setting, or, with
    ``new_keys``, be new keys in an existing table (``load`` then lets the table's reader judge them)."""
    out = copy.deepcopy(raw)
    for key, value in parse_overrides(overrides).items():
        dotted = ALIASES.get(key, key)
        parts = dotted.split(".")
        node = out
        for i, part in enumerate(parts[:-1]):
            if isinstance(node, list):
                try:
                    node = node[int(part)]
                    continue
                except (ValueError, IndexError):
                    raise ScenarioError(f"{file}: --set {key}: no entry {part!r} in {'.'.join(parts[:i])}") from None
            if part not in node and dotted in ALIASES.values():
                node[part] = {}  # a known setting in a table the file leaves out
            if part not in node or not isinstance(node[part], (dict, list)):
                raise UnknownSetting(f"{file}: --set {key}: unknown section {'.'.join(parts[:i + 1])!r}; "
                                     f"valid keys are {valid_keys(raw)}", key)
            node = node[part]
        leaf = parts[-1]
        if isinstance(node, list):
            raise ScenarioError(f"{file}: --set {key}: give a key inside the list entry")
        if leaf not in node and dotted not in ALIASES.values() and not new_keys:
            raise UnknownSetting(f"{file}: --set {key}: unknown key; valid keys are {valid_keys(raw)}", key)
        node[leaf] = value
    return out


def settings(name_or_path: str | os.PathLike) -> list[str]:
    """The keys a scenario accepts as overrides: its dotted keys (its base's too, ``based_on``) and the aliases."""
    return valid_keys(read(locate(name_or_path)))


def valid_keys(raw: dict) -> list[str]:
    keys = set(ALIASES)
    for sec, table in raw.items():
        if isinstance(table, dict):
            keys.update(f"{sec}.{k}" for k in table)
        elif isinstance(table, list):
            keys.add(f"{sec}.N.KEY")
    return sorted(keys)
