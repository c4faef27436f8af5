"""smgym: the sliding-mode supervisory loop of Gracia, Garelli and Sala for redundant robot arms."""

__version__ = "0.1.0"

from .envs import ENV_IDS, make  # noqa: E402  (registers the Gymnasium ids)

__all__ = ["ENV_IDS", "make"]
