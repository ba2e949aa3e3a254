"""The policy network's action mean as one compiled kernel, for acting in the loop.

Acting through torch costs tens of microseconds of dispatch for a network this small (a
140-float observation, two hidden layers), more than the arithmetic. :class:`MeanNetwork` runs
the deterministic path of an SB3 ``ActorCriticPolicy`` built by :mod:`baselines.policy`,
observation scaling, the policy MLP and the action layer, in one numba call on NumPy *views* of
the torch parameters: in-place updates (an optimiser step, ``load_state_dict``) are seen at once,
with no copy to refresh. The products are float32 BLAS calls, like torch's, so it agrees with
the torch forward pass to float32 rounding.
"""

from __future__ import annotations

import numba
import numpy as np
import torch
from numpy.typing import NDArray
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn

ACTIVATION_CODES: dict[type[nn.Module], int] = {nn.Tanh: 0, nn.ReLU: 1}
"""Hidden activations the kernel implements, by module type."""


@numba.njit(cache=True)
def _mean_actions(
    observations: NDArray[np.float32],
    offset: NDArray[np.float32],
    scale: NDArray[np.float32],
    clip: float,
    weights: tuple[NDArray[np.float32], ...],
    biases: tuple[NDArray[np.float32], ...],
    activation: int,
    clip_actions: bool,
    out: NDArray[np.float32],
) -> int:
    """Write every row's action mean (clipped to [-1, 1] if ``clip_actions``) to ``out``.

    Returns -1, or the index of the first row holding NaN or inf (then ``out`` is not written).
    """
    rows, size = observations.shape
    for row in range(rows):
        for j in range(size):
            if not np.isfinite(observations[row, j]):
                return row
    layers = len(weights)
    x = np.empty(size, dtype=np.float32)
    for row in range(rows):
        for j in range(size):
            value = (observations[row, j] - offset[j]) / scale[j]
            x[j] = min(max(value, -clip), clip)
        y = x
        for layer in range(layers):
            y = np.dot(weights[layer], y) + biases[layer]
            if layer < layers - 1:
                if activation == 0:
                    y = np.tanh(y)
                else:
                    y = np.maximum(y, np.float32(0.0))
        if clip_actions:
            y = np.minimum(np.maximum(y, np.float32(-1.0)), np.float32(1.0))
        out[row, :] = y
    return -1


def _view(tensor: torch.Tensor) -> NDArray[np.float32]:
    array = tensor.detach().numpy()
    if array.dtype != np.float32 or not array.flags.c_contiguous:
        raise ValueError("policy parameters must be contiguous float32 CPU tensors")
    return array


class MeanNetwork:
    """The deterministic action (Gaussian mean, clipped to [-1, 1]) of an ``ActorCriticPolicy``.

    Supports the networks :func:`baselines.policy.build_policy` makes: an
    :class:`~baselines.policy.ObservationScaler` features extractor and a policy MLP of
    ``Linear`` layers with one hidden activation (tanh or ReLU).

    Raises:
        ValueError: a network of another shape.
    """

    def __init__(self, policy: ActorCriticPolicy, clip: float) -> None:
        extractor = policy.features_extractor
        offset, scale = getattr(extractor, "offset", None), getattr(extractor, "scale", None)
        if not isinstance(offset, torch.Tensor) or not isinstance(scale, torch.Tensor):
            raise ValueError("the policy's features extractor is not an ObservationScaler")
        linears: list[nn.Linear] = []
        activations = set()
        for module in policy.mlp_extractor.policy_net:
            if isinstance(module, nn.Linear):
                linears.append(module)
            elif type(module) in ACTIVATION_CODES:
                activations.add(ACTIVATION_CODES[type(module)])
            else:
                raise ValueError(f"unsupported layer {type(module).__name__} in the policy MLP")
        if not isinstance(policy.action_net, nn.Linear) or len(activations) > 1:
            raise ValueError("the policy MLP must use one activation and a linear action layer")
        linears.append(policy.action_net)
        self._offset = _view(offset)
        self._scale = _view(scale)
        self._clip = float(clip)
        # Tuples, not numba typed lists: a call unboxes a tuple of arrays about 1.3 us faster.
        self._weights = tuple(_view(layer.weight) for layer in linears)
        self._biases = tuple(_view(layer.bias) for layer in linears)
        self._activation = activations.pop() if activations else 0
        self.action_size = int(linears[-1].out_features)

    def __call__(
        self, observations: NDArray[np.float32], clip_actions: bool = True
    ) -> NDArray[np.float32]:
        """Action means ``(B, action_size)`` for float32 observations ``(B, size)``.

        Args:
            observations: C-contiguous float32 rows.
            clip_actions: clip the means to the action bounds [-1, 1].

        Raises:
            ValueError: a row holding NaN or inf (named by its index).
        """
        out = np.empty((observations.shape[0], self.action_size), dtype=np.float32)
        bad = _mean_actions(
            observations,
            self._offset,
            self._scale,
            self._clip,
            self._weights,
            self._biases,
            self._activation,
            clip_actions,
            out,
        )
        if bad >= 0:
            raise ValueError(f"observation row {bad} holds NaN or inf")
        return out
