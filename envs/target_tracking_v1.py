"""``target_tracking_v1``: an older version, kept so that the results run on it replay.

v1 is v2 with the cooperative target estimator's linear algebra on LAPACK and BLAS
(:attr:`envs.config.CTEConfig.linear_algebra` ``"lapack"``) instead of the closed form, and so
also without v3's track re-acquisition (``reacquire_after_s`` inf): every entry point here
forces both fields, whatever ``config`` says, keeps the rest of the config and takes the
arguments of :mod:`envs.target_tracking_v3`'s. New code should use v3 (see the version history
in :mod:`envs.env`).
"""

from __future__ import annotations

import math

from envs.pinned_version import PinnedVersion

VERSION = PinnedVersion(
    name="target_tracking_v1",
    cte_fields={"linear_algebra": "lapack", "reacquire_after_s": math.inf},
)
"""v1's name and forced CTE fields."""

parallel_env = VERSION.parallel_env
raw_env = VERSION.raw_env
env = VERSION.env
gym_env = VERSION.gym_env
