"""Policies: robot controllers, obstacle adversaries (scripted and learned) and target motions.

Each module registers its classes by name in :mod:`navgame.registry` when imported; importing this package
registers them all. Build any of them from a spec string with :func:`make_controller`, :func:`make_adversary`
or :func:`make_target_motion` (``navgame list`` shows names and options).
"""

from navgame import registry
from navgame.policies import falsify, learned, portfolio, redteam, union  # noqa: F401 - importing them registers their adversaries
from navgame.policies.adversaries import Adversary
from navgame.policies.controllers import Controller, make_controller
from navgame.policies.motions import TargetMotion, make_target_motion

__all__ = [
    "Adversary",
    "Controller",
    "TargetMotion",
    "make_adversary",
    "make_controller",
    "make_target_motion",
]


def make_adversary(spec: str | Adversary) -> Adversary:
    """Build an adversary from ``"name:key=value,..."`` (``"swarm:nu1=3,nu2=5"``), ``"ppo:PATH"`` or
    ``"package.module:Class[:key=value,...]"``; an :class:`Adversary` passes through."""
    if isinstance(spec, Adversary):
        return spec
    adv = registry.build("adversary", spec)
    if not callable(getattr(adv, "act", None)):
        raise registry.RegistryError(
            f"adversary spec {spec!r} built a {type(adv).__name__} without act(sim); subclass "
            "navgame.policies.Adversary"
        )
    return adv
