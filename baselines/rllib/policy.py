"""A trained RLlib RLModule as a :class:`controllers.Controller` (torch, no Ray cluster)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from controllers.protocol import ACTION_SIZE, Policy, PredictCall, Prediction
from envs import ObservationLayout

_INSTALL_HINT = "pip install -e '.[ray]' (or make setup-ray)"


def _require_rllib() -> None:
    """Raise ``ImportError`` naming the extra when RLlib is not installed."""
    try:
        import ray.rllib  # noqa: F401
    except ImportError as error:
        raise ImportError(
            f"RLlib is not installed; it is in the optional ray extra: {_INSTALL_HINT}"
        ) from error


class RLlibPolicy(Policy):
    """One trained RLlib RLModule as a :class:`controllers.Controller` for one robot or a batch.

    Actions come from the module's ``forward_inference`` (torch, no Ray cluster), one row at a
    time: the action distribution inputs are a diagonal Gaussian's mean and log std.
    Deterministic actions are the mean, stochastic ones are drawn with the policy's own
    generator (seeded by :meth:`reset`); both are clipped to ``[-1, 1]``, as RLlib clips them
    before ``env.step``.

    Args:
        module: a torch RLModule with a diagonal Gaussian over ``Box(-1, 1, (3,))`` actions.
        layout: observation layout the module was trained for.
        metadata: training summary (the checkpoint's metadata and the module id).

    Raises:
        ValueError: a module for other spaces or another action distribution.
    """

    def __init__(
        self, module: Any, layout: ObservationLayout, metadata: dict[str, Any] | None = None
    ) -> None:
        _require_rllib()
        from ray.rllib.core.columns import Columns
        from ray.rllib.core.distribution.torch.torch_distribution import TorchDiagGaussian

        if tuple(module.observation_space.shape) != (layout.size,):
            raise ValueError(
                f"the module takes observations of shape {module.observation_space.shape}, "
                f"the layout has size {layout.size}"
            )
        action_space = module.action_space
        if (
            tuple(action_space.shape) != (ACTION_SIZE,)
            or not np.all(action_space.low == -1.0)
            or not np.all(action_space.high == 1.0)
        ):
            raise ValueError(f"the module acts in {action_space}, not Box(-1, 1, ({ACTION_SIZE},))")
        distribution = module.get_inference_action_dist_cls()
        if not issubclass(distribution, TorchDiagGaussian):
            raise ValueError(
                f"expected a diagonal Gaussian action distribution, got {distribution}"
            )
        super().__init__(layout.size)
        module.eval()
        self.module = module
        self.layout = layout
        self.metadata = dict(metadata or {})
        self._obs_key = Columns.OBS
        self._inputs_key = Columns.ACTION_DIST_INPUTS
        self._generator = torch.Generator().manual_seed(0)

    def reset(self, seed: int | None = None) -> None:
        """Reseed the generator of stochastic actions (when ``seed`` is given)."""
        if seed is not None:
            self._generator = torch.Generator().manual_seed(int(seed))

    def _gaussian(self, observations: NDArray[np.floating]) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and standard deviation ``(B, 3)`` of the action distribution for ``(B, size)``.

        Rows go through the module one at a time: torch rounds a batched product differently
        from a single row's (by about 1e-7), and an action must not depend on its batch.
        """
        rows = torch.as_tensor(observations, dtype=torch.float32)
        with torch.no_grad():
            inputs = torch.cat(
                [
                    self.module.forward_inference({self._obs_key: row})[self._inputs_key]
                    for row in rows.split(1)
                ]
            )
        mean, log_std = inputs.chunk(2, dim=-1)
        return mean, log_std.exp()

    def _predict_batch(self, call: PredictCall) -> Prediction:
        """Not recurrent: ``state`` and ``episode_start`` are unused. A non-finite observation
        raises ``ValueError`` naming its row."""
        batch = np.asarray(call.observations, dtype=np.float32)
        bad = np.flatnonzero(~np.isfinite(batch).all(axis=1))
        if bad.size:
            raise ValueError(f"observation row {int(bad[0])} holds NaN or inf")
        mean, std = self._gaussian(batch)
        if call.deterministic:
            return mean.numpy(), None
        return (mean + std * torch.randn(mean.shape, generator=self._generator)).numpy(), None
