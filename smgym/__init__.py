"""smgym: the sliding-mode supervisory loop of Gracia, Garelli and Sala for redundant robot arms.

The core rooms (``robots``, ``constraints``, ``resolution``, ``supervisor``, ``control``, ``scenario``,
``casestudy``, ``metrics``) need numpy alone. ``import smgym`` also registers the Gymnasium ids when gymnasium is
installed (it is a dependency of the package, so normally it is, and then it is imported here).
"""

__version__ = "0.1.0"

try:
    import gymnasium  # noqa: F401
except ModuleNotFoundError as e:  # the core runs without it; the environments need it
    if e.name != "gymnasium":
        raise
    __all__: list[str] = []
else:
    from .envs import ENV_IDS, make  # registers the Gymnasium ids

    __all__ = ["ENV_IDS", "make"]
