"""Action sources: hand-written joint-velocity commands with the stable-baselines3 ``predict`` interface.

``PseudoInverse`` (eq. 53 with b = 0), ``GradientProjection`` (eqs. 6, 9, 10) and ``PotentialField``
(Khatib-style repulsion) are built from an smgym environment and map its observations to normalised actions,
so they drop in wherever an SB3 policy is expected::

    env = gym.make("smgym/Iiwa-Track-v0", filter="sliding-mode")
    source = SOURCES["gradient-projection"](env, k=50.0)
    action, _ = source.predict(obs)
"""

from .base import Observation, Source, Tracking
from .gradient_projection import GradientProjection
from .potential_field import PotentialField
from .pseudo_inverse import PseudoInverse

#: name -> source class
SOURCES = {"pseudo-inverse": PseudoInverse, "gradient-projection": GradientProjection,
           "potential-field": PotentialField}

__all__ = ["SOURCES", "GradientProjection", "Observation", "PotentialField", "PseudoInverse", "Source", "Tracking"]
