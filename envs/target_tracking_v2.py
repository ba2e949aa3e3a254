"""``target_tracking_v2``: the previous version, kept so that the results run on it replay.

v2 is v3 without the cooperative target estimator's track re-acquisition
(:attr:`envs.config.CTEConfig.reacquire_after_s` inf instead of 0.3 s): every entry point here
forces that field, whatever ``config`` says, keeps the rest of the config (the closed-form
algebra by default) and takes the arguments of :mod:`envs.target_tracking_v3`'s. New code
should use v3 (see the version history in :mod:`envs.env`).
"""

from __future__ import annotations

import math

from envs.pinned_version import PinnedVersion

VERSION = PinnedVersion(name="target_tracking_v2", cte_fields={"reacquire_after_s": math.inf})
"""v2's name and forced CTE fields."""

parallel_env = VERSION.parallel_env
raw_env = VERSION.raw_env
env = VERSION.env
gym_env = VERSION.gym_env
