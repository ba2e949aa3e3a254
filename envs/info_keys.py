"""The names the env reports under: contact kinds and the flat info keys.

A module of its own, importing neither pymunk nor the env, so that code which only reads
infos or episode logs (``train.metrics``, evaluators, loggers) can name them without building
a world. :mod:`envs.physics` counts contacts in :data:`CONTACT_KINDS` order and
:class:`envs.env.TargetTrackingEnv` reports :data:`INFO_KEYS` on every step.
"""

from __future__ import annotations

from envs.cost import TERM_KEYS

CONTACT_KINDS: tuple[str, ...] = ("robot_obstacle", "robot_robot", "robot_target")
"""The kinds of contact pymunk reports, in the order of the contact counts' last axis."""
COST_INFO_KEYS: tuple[str, ...] = tuple(f"cost_{term}" for term in TERM_KEYS)
"""Info keys of the weighted cost terms, in :data:`envs.cost.TERM_KEYS` order."""
CONTACT_INFO_KEYS: tuple[str, ...] = tuple(f"contacts_{kind}" for kind in CONTACT_KINDS)
"""Info keys of this step's contact counts, in :data:`CONTACT_KINDS` order."""
INFO_KEYS: tuple[str, ...] = (
    *COST_INFO_KEYS,
    *CONTACT_INFO_KEYS,
    "distance_to_target_m",
    "merged_covariance_det",
    "target_visible",
    "time_s",
    "TimeLimit.truncated",
)
"""Every key of ``infos[agent]``, present on every step (see :mod:`envs.env`)."""
