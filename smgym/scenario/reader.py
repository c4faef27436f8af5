"""Typed access to one table of a scenario file, whichever it is: numbers (or expressions of ``pi``), vectors and
strings, range-checked where they are read, and errors that name the file and the key.

Values carry no units here; each table's reader says what its keys are in.
"""

from __future__ import annotations

import ast
import math
import operator
import re
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager

import numpy as np

from .errors import ScenarioError, UnknownKeys

_OPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
        ast.Pow: operator.pow, ast.USub: operator.neg, ast.UAdd: operator.pos}


def _expr(node: ast.AST) -> float:
    if isinstance(node, ast.Expression):
        return _expr(node.body)
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        return float(node.value)
    if isinstance(node, ast.Name) and node.id == "pi":
        return math.pi
    if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
        return _OPS[type(node.op)](_expr(node.left), _expr(node.right))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
        return _OPS[type(node.op)](_expr(node.operand))
    raise ValueError


#: callbacks told of every key a Reader reads (``watching``): (table, key, facts)
_WATCHERS: list[Callable[[str, str, dict], None]] = []


@contextmanager
def watching(callback: Callable[[str, str, dict], None]) -> Iterator[None]:
    """Within the context, every key any Reader reads is reported to ``callback(where, key, facts)``: ``where`` the
    table ("constraints[2]"), ``facts`` what the read declares: ``type`` (number, numbers, text, texts, any), the
    ``default`` (absent: required), the bounds ``gt``, ``ge``, ``le``, ``integer``, a vector's ``length`` and a
    text's ``choices``; ``{"optional": True}`` when a reader asks whether the table gives the key before reading
    it. The scenario file reference of the manual is made this way, from the readers themselves."""
    _WATCHERS.append(callback)
    try:
        yield
    finally:
        _WATCHERS.remove(callback)


def dotted(where: str, key: str) -> str:
    """The dotted key of ``key`` in table ``where`` ("constraints[0]", "K" -> "constraints.0.K")."""
    prefix = re.sub(r"\[(\d+)\]", r".\1", where)
    return key if prefix == "scenario" else f"{prefix}.{key}"


@contextmanager
def wrapped(prefix: str) -> Iterator[None]:
    """Turn a ValueError raised inside into one ScenarioError prefixed ``prefix``; a ScenarioError (already
    naming its file and key) passes through as it is."""
    try:
        yield
    except ScenarioError:
        raise
    except ValueError as e:
        raise ScenarioError(f"{prefix}: {e}") from None


class Reader:
    """Typed access to one table of a scenario, with errors that name the file and key.

    Every number can be range-checked where it is read (``gt``, ``ge``: strict and non-strict lower bounds, ``le``
    an upper one; ``integer``), so a bad value is reported under its own key
    (``simulation.t_max: must be > 0, got -1``).
    """

    def __init__(self, table: Mapping, where: str, file: str):
        if not isinstance(table, Mapping):
            raise ScenarioError(f"{file}: [{where}] must be a table, got {table!r}")
        self.table, self.where, self.file = table, where, file
        self.used: set[str] = set()

    def err(self, key: str, msg: str) -> ScenarioError:
        return ScenarioError(f"{self.file}: {self.where}.{key}: {msg}")

    def building(self, key: str | None = None):
        """A context in which a ValueError of an object built from this table becomes one ScenarioError, under
        ``key`` if given (else the table); a ScenarioError raised while reading passes through (no second prefix)."""
        return wrapped(f"{self.file}: {self.where}.{key}" if key is not None else f"{self.file}: [{self.where}]")

    def has(self, key: str) -> bool:
        """Whether the table gives ``key``; a key asked about first is optional, whatever its read says."""
        for watcher in _WATCHERS:
            watcher(self.where, key, {"optional": True})
        return key in self.table

    def _tell(self, key: str, **facts) -> None:
        for watcher in _WATCHERS:
            watcher(self.where, key, {k: v for k, v in facts.items() if v is not None and v is not ...}
                    | ({"required": True} if facts.get("default", None) is ... else {}))

    def raw(self, key: str, default=...):
        if _WATCHERS:
            self._tell(key, type="any", default=default)
        return self._get(key, default)

    def _get(self, key: str, default):
        self.used.add(key)
        if key not in self.table:
            if default is ...:
                raise self.err(key, "missing")
            return default
        return self.table[key]

    def num(self, key: str, default=..., *, gt: float | None = None, ge: float | None = None,
            le: float | None = None, integer: bool = False) -> float | None:
        if _WATCHERS:
            self._tell(key, type="integer" if integer else "number", default=default, gt=gt, ge=ge, le=le)
        v = self._get(key, default)
        if v is None:
            return None
        x = self.to_num(key, v)
        self._check(key, np.array([x]), gt, ge, le, integer, f"{x:g}")
        return x

    def to_num(self, key: str, v) -> float:
        if isinstance(v, bool):
            raise self.err(key, f"expected a number, got {v!r}")
        if isinstance(v, (int, float)):
            x = float(v)
        elif isinstance(v, str):
            try:
                x = _expr(ast.parse(v, mode="eval"))
            except (SyntaxError, ValueError, ZeroDivisionError, OverflowError):
                raise self.err(key, f"cannot read {v!r} as a number (numbers or expressions of pi)") from None
        else:
            raise self.err(key, f"expected a number, got {v!r}")
        if not math.isfinite(x):
            raise self.err(key, f"must be finite, got {v!r}")
        return x

    def vec(self, key: str, length: int | None = None, default=..., *, gt: float | None = None,
            ge: float | None = None) -> np.ndarray | None:
        if _WATCHERS:
            self._tell(key, type="numbers", default=default, length=length, gt=gt, ge=ge)
        v = self._get(key, default)
        if v is None:
            return None
        if not isinstance(v, list):
            v = [v]
        out = np.array([self.to_num(key, x) for x in v])
        if length is not None and out.shape != (length,):
            raise self.err(key, f"expected {length} numbers, got {len(out)}")
        self._check(key, out, gt, ge, None, False, out.tolist())
        return out

    def _check(self, key: str, x: np.ndarray, gt, ge, le, integer: bool, shown) -> None:
        if gt is not None and not np.all(x > gt):
            raise self.err(key, f"must be > {gt:g}, got {shown}")
        if ge is not None and not np.all(x >= ge):
            raise self.err(key, f"must be >= {ge:g}, got {shown}")
        if le is not None and not np.all(x <= le):
            raise self.err(key, f"must be <= {le:g}, got {shown}")
        if integer and not np.all(x == np.round(x)):
            raise self.err(key, f"must be an integer, got {shown}")

    def text(self, key: str, default=..., choices: Iterable[str] | None = None) -> str:
        if _WATCHERS:
            self._tell(key, type="text", default=default, choices=None if choices is None else tuple(choices))
        v = self._get(key, default)
        if not isinstance(v, str):
            raise self.err(key, f"expected a string, got {v!r}")
        if choices is not None and v not in choices:
            raise self.err(key, f"unknown value {v!r}; valid values are {sorted(choices)}")
        return v

    def texts(self, key: str, default=...) -> list:
        if _WATCHERS:
            self._tell(key, type="texts", default=default)
        v = self._get(key, default)
        if v is None:
            return None
        if isinstance(v, (str, int)):
            v = [v]
        if not isinstance(v, list) or not v:
            raise self.err(key, f"expected a non-empty list, got {v!r}")
        return list(v)

    def done(self) -> None:
        extra = sorted(set(self.table) - self.used)
        if extra:
            raise UnknownKeys(f"{self.file}: [{self.where}] has unknown keys {extra}; valid keys are "
                              f"{sorted(self.used)}", self.where, [dotted(self.where, k) for k in extra],
                              sorted(dotted(self.where, k) for k in self.used))
