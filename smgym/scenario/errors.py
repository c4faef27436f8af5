"""The errors of a scenario that cannot be found, read or built; each message names the file and the key."""

from __future__ import annotations


class ScenarioError(ValueError):
    """A scenario that cannot be found or is malformed."""


class UnknownSetting(ScenarioError):
    """An override whose key the scenario does not have; ``key`` is the key as given."""

    def __init__(self, message: str, key: str):
        super().__init__(message)
        self.key = key


class UnknownKeys(ScenarioError):
    """A table with keys the loader does not read: ``where`` (the table, "supervisor", "constraints[0]"), the
    ``keys`` it does not know and the ``valid`` ones (both as dotted keys)."""

    def __init__(self, message: str, where: str, keys: list[str], valid: list[str]):
        super().__init__(message)
        self.where, self.keys, self.valid = where, keys, valid
