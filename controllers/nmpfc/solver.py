"""iRprop-: resilient propagation on a box, batched over problems and starts.

Rprop adapts one step size per variable from the sign of its gradient only: it grows by
``eta_plus`` while the sign holds and shrinks by ``eta_minus`` when it flips. In the iRprop-
variant a flip also zeroes that gradient, so the variable takes no step in that iteration and
its next step starts afresh. Signs are what matter, so the cost's scale does not; step sizes are
fractions of each variable's half range, so one setting fits m/s and rad/s alike.

Gradients are central finite differences, and all ``2 n`` perturbations of every start of every
problem go to the objective in one batched call, with the current points themselves: one call
per iteration. Perturbations are clipped into the box and divided by the actual spacing, which
makes them one-sided at a bound. The best point ever evaluated is returned, not the last.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

BatchObjective = Callable[[NDArray[np.float64]], NDArray[np.float64]]
"""Maps points ``(B, C, n)`` to values ``(B, C)``: ``B`` problems, ``C`` points each."""


@dataclass(frozen=True, kw_only=True)
class RpropSettings:
    """Budget and step-size adaptation of :func:`irprop_minus` (validated by the caller)."""

    iterations: int
    """Objective calls (each gives values and gradients of every start)."""
    initial_step: float
    """First step, as a fraction of each variable's half range."""
    step_min: float
    """Smallest step, fraction of the half range."""
    step_max: float
    """Largest step, fraction of the half range."""
    eta_plus: float
    """Step growth while the gradient keeps its sign (> 1)."""
    eta_minus: float
    """Step shrink factor when the gradient changes sign (in (0, 1))."""
    fd_step: float
    """Finite-difference spacing, fraction of the half range."""


@dataclass(frozen=True)
class RpropResult:
    """Best point found for each problem."""

    x: NDArray[np.float64]
    """``(B, n)`` best point."""
    value: NDArray[np.float64]
    """``(B,)`` objective at ``x``."""
    iterations: int
    """Objective calls made."""


def irprop_minus(
    objective: BatchObjective,
    starts: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    settings: RpropSettings,
) -> RpropResult:
    """Minimise ``objective`` over the box ``[lower, upper]`` from several starts per problem.

    Args:
        objective: batched objective, see :data:`BatchObjective`.
        starts: ``(B, S, n)`` start points; they are clipped into the box.
        lower: ``(n,)`` lower bounds.
        upper: ``(n,)`` upper bounds.
        settings: iteration budget and step adaptation.

    Returns:
        The best evaluated point over all iterations and starts of each problem.
    """
    n_problems, n_starts, n = starts.shape
    half_range = 0.5 * (upper - lower)
    step_min = settings.step_min * half_range
    step_max = settings.step_max * half_range
    spacing = settings.fd_step * half_range
    # Each start is evaluated with its 2n central-difference neighbours: offsets 0, +h e_i, -h e_i.
    offsets = np.concatenate([np.zeros((1, n)), np.diag(spacing), -np.diag(spacing)])

    x = np.clip(starts, lower, upper)
    step = np.broadcast_to(settings.initial_step * half_range, x.shape).copy()
    previous_gradient = np.zeros_like(x)
    best_x = x[:, 0].copy()
    best_value = np.full(n_problems, np.inf)
    rows = np.arange(n_problems)

    for iteration in range(settings.iterations):
        points = np.clip(x[:, :, None, :] + offsets, lower, upper)
        values = objective(points.reshape(n_problems, n_starts * (2 * n + 1), n))
        values = values.reshape(n_problems, n_starts, 2 * n + 1)

        start = np.argmin(values[:, :, 0], axis=1)
        current = values[rows, start, 0]
        better = current < best_value
        best_value = np.where(better, current, best_value)
        best_x = np.where(better[:, None], x[rows, start], best_x)
        if iteration == settings.iterations - 1:
            break

        # Clipped neighbours sit closer than h: divide by the spacing actually used.
        used = np.diagonal(points[:, :, 1 : n + 1] - points[:, :, n + 1 :], axis1=2, axis2=3)
        gradient = (values[:, :, 1 : n + 1] - values[:, :, n + 1 :]) / used
        agreement = gradient * previous_gradient
        step = np.where(
            agreement > 0,
            np.minimum(step * settings.eta_plus, step_max),
            np.where(agreement < 0, np.maximum(step * settings.eta_minus, step_min), step),
        )
        gradient = np.where(agreement < 0, 0.0, gradient)
        x = np.clip(x - np.sign(gradient) * step, lower, upper)
        previous_gradient = gradient

    return RpropResult(x=best_x, value=best_value, iterations=settings.iterations)


def shift_controls(controls: NDArray[np.float64]) -> NDArray[np.float64]:
    """Warm start for the next period: drop the first control, repeat the last.

    Args:
        controls: ``(..., Nc, 3)`` the plan found this period.
    """
    return np.concatenate([controls[..., 1:, :], controls[..., -1:, :]], axis=-2)
