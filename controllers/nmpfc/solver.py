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

The box may be sheared: variable ``i``'s bounds then move with variable ``i - 1`` by
``shear[i]`` per unit (:attr:`RpropBox.shear`), which is the box of controls searched in
sheared coordinates ``z_i = x_i + shear[i] x_{i-1}`` (:func:`to_sheared`). The NMPFC searches
each yaw rate that way, together with its lateral speed as an orbit: a sign-based step moves
one variable at a time, and a valley running across two of them (slide along the ring and turn
to keep facing the ball) stalls it.

Starts mostly matter early: a start that leads to a poor basin usually shows it within a few
iterations. After ``all_starts_iterations`` calls only each problem's best start continues, so
the extra starts cost a few iterations rather than a whole run each. The bookkeeping between
objective calls runs in compiled kernels, one pass over the batch each.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from envs.cost.gradients import sign_or

BatchObjective = Callable[[NDArray[np.float64]], NDArray[np.float64]]
"""Maps points ``(B, C, n)`` to values ``(B, C)``: ``B`` problems, ``C`` points each."""


@dataclass(frozen=True, kw_only=True)
class RpropSettings:
    """Budget and step-size adaptation of :func:`irprop_minus` (validated by the caller)."""

    iterations: int
    """Objective calls (each gives values and gradients of every start)."""
    initial_step: float
    """First step, as a fraction of each variable's half range."""
    warm_initial_step: float | None = None
    """First step of the first start of each problem (the warm start), fraction of the half
    range; ``None``: ``initial_step``. A warm start already sits near the optimum, and a large
    first step throws it out of its basin, to come back only after several halvings."""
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
    all_starts_iterations: int | None = None
    """Objective calls made from every start; after them only each problem's best start (by
    the cost of its current point) continues. ``None``: every start runs to the end."""

    def box(
        self,
        lower: NDArray[np.float64],
        upper: NDArray[np.float64],
        shear: NDArray[np.float64] | None = None,
    ) -> RpropBox:
        """These settings on the box ``[lower, upper]``, in the variables' own units, sheared
        by ``shear`` ``(n,)`` (:attr:`RpropBox.shear`; None: not sheared). Steps and spacings
        are fractions of the unsheared half ranges."""
        lower = np.ascontiguousarray(lower, dtype=np.float64)
        upper = np.ascontiguousarray(upper, dtype=np.float64)
        half_range = 0.5 * (upper - lower)
        warm = self.initial_step if self.warm_initial_step is None else self.warm_initial_step
        if shear is None:
            shear = np.zeros_like(lower)
        shear = np.ascontiguousarray(shear, dtype=np.float64)
        chained = shear.shape == lower.shape and bool(np.any((shear[1:] != 0) & (shear[:-1] != 0)))
        if (
            shear.shape != lower.shape
            or not np.all(np.isfinite(shear))
            or shear[:1].any()
            or chained
        ):
            raise ValueError(
                "RpropBox.shear must be finite, one per variable, 0 for the first and for the "
                f"variable before each sheared one, got {shear!r}"
            )
        return RpropBox(
            lower=lower,
            upper=upper,
            shear=shear,
            spacing=self.fd_step * half_range,
            step_min=self.step_min * half_range,
            step_max=self.step_max * half_range,
            initial_step=self.initial_step * half_range,
            warm_initial_step=warm * half_range,
            eta_plus=float(self.eta_plus),
            eta_minus=float(self.eta_minus),
        )


class RpropBox(NamedTuple):
    """The box and the step adaptation of one solve, in the variables' own units, as the
    compiled iRprop- step reads them (:meth:`RpropSettings.box`)."""

    lower: NDArray[np.float64]
    """``(n,)`` lower bounds."""
    upper: NDArray[np.float64]
    """``(n,)`` upper bounds."""
    shear: NDArray[np.float64]
    """``(n,)``: variable ``i`` is bounded by ``lower[i] + shear[i] x[i - 1]`` and
    ``upper[i] + shear[i] x[i - 1]`` (0: by ``lower[i]`` and ``upper[i]``). ``shear[0]`` is 0,
    and so is the shear of the variable before each sheared one: ``x[i - 1]`` is then the same
    in both coordinates (:func:`to_sheared`)."""
    spacing: NDArray[np.float64]
    """``(n,)`` finite-difference spacing."""
    step_min: NDArray[np.float64]
    """``(n,)`` smallest step."""
    step_max: NDArray[np.float64]
    """``(n,)`` largest step."""
    initial_step: NDArray[np.float64]
    """``(n,)`` first step."""
    warm_initial_step: NDArray[np.float64]
    """``(n,)`` first step of the first start of each problem."""
    eta_plus: float
    """Step growth while the gradient keeps its sign."""
    eta_minus: float
    """Step shrink factor when the gradient changes sign."""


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
    shear: NDArray[np.float64] | None = None,
) -> RpropResult:
    """Minimise ``objective`` over the box ``[lower, upper]`` from several starts per problem.

    Args:
        objective: batched objective, see :data:`BatchObjective`.
        starts: ``(B, S, n)`` start points; they are clipped into the box.
        lower: ``(n,)`` lower bounds.
        upper: ``(n,)`` upper bounds.
        settings: iteration budget and step adaptation.
        shear: ``(n,)`` the box's shear (:attr:`RpropBox.shear`); None: not sheared.

    Returns:
        The best evaluated point over all iterations and starts of each problem.
    """
    n_problems, _, n = starts.shape
    box = settings.box(lower, upper, shear)

    x = clip_into(np.asarray(starts, dtype=np.float64), box)
    step = np.broadcast_to(box.initial_step, x.shape).copy()
    step[:, 0] = box.warm_initial_step
    previous_gradient = np.zeros_like(x)
    best_x = x[:, 0].copy()
    best_value = np.full(n_problems, np.inf)
    best_starts = np.zeros(n_problems, dtype=np.int64)

    for iteration in range(settings.iterations):
        # A fresh array each time: the objective may keep the points it was given.
        points = np.empty((n_problems, x.shape[1], 2 * n + 1, n))
        _neighbours(x, box, points)
        values = objective(points.reshape(n_problems, -1, n))
        values = np.ascontiguousarray(values, dtype=np.float64).reshape(points.shape[:3])
        _keep_best(values, x, best_x, best_value, best_starts)
        if iteration == settings.iterations - 1:
            break
        if iteration + 1 == settings.all_starts_iterations and x.shape[1] > 1:
            keep = (np.arange(n_problems), best_starts)
            x, step = x[keep][:, None], step[keep][:, None]
            previous_gradient = previous_gradient[keep][:, None]
            values, points = values[keep][:, None], points[keep][:, None]
        _rprop_step(values, points, x, step, previous_gradient, box)

    return RpropResult(x=best_x, value=best_value, iterations=settings.iterations)


# error_model="numpy" here and below, as in envs.cost_terms: inf or NaN like numpy instead of
# raising. The per-start helpers are inlined, so that the fused solve of the NMPFC
# (controllers.nmpfc.cost) runs exactly these operations.
def clip_into(x: NDArray[np.float64], box: RpropBox) -> NDArray[np.float64]:
    """``x`` ``(..., n)`` clipped into the (sheared) box, a new array."""
    out = np.clip(x, box.lower, box.upper)
    for i in np.flatnonzero(box.shear):
        offset = box.shear[i] * out[..., i - 1]
        out[..., i] = np.minimum(
            np.maximum(x[..., i], box.lower[i] + offset), box.upper[i] + offset
        )
    return out


def to_sheared(x: NDArray[np.float64], shear: NDArray[np.float64]) -> NDArray[np.float64]:
    """Points ``(..., n)`` in the sheared coordinates ``z_i = x_i + shear[i] x_{i-1}``."""
    z = np.array(x, dtype=np.float64)
    for i in np.flatnonzero(shear):
        z[..., i] = x[..., i] + shear[i] * x[..., i - 1]
    return z


def from_sheared(z: NDArray[np.float64], shear: NDArray[np.float64]) -> NDArray[np.float64]:
    """Points ``(..., n)`` back from the sheared coordinates (:func:`to_sheared`), exactly as
    the compiled solve maps them (:func:`unshear_into`)."""
    x = np.array(z, dtype=np.float64)
    for i in np.flatnonzero(shear):
        x[..., i] = z[..., i] - shear[i] * z[..., i - 1]
    return x


@njit(cache=True, error_model="numpy", inline="always")
def sheared_bound(value: float, i: int, x: NDArray[np.float64], box: RpropBox) -> float:
    """``value`` for variable ``i`` of the point ``x`` clipped into its (sheared) bounds, given
    ``x[i - 1]``."""
    if box.shear[i] != 0.0:
        offset = box.shear[i] * x[i - 1]
        return min(max(value, box.lower[i] + offset), box.upper[i] + offset)
    return min(max(value, box.lower[i]), box.upper[i])


@njit(cache=True, error_model="numpy", inline="always")
def unshear_into(
    z: NDArray[np.float64], shear: NDArray[np.float64], out: NDArray[np.float64]
) -> None:  # pragma: no cover - compiled
    """``out`` ``(n,)``: the point ``z`` back from the sheared coordinates (:func:`to_sheared`)."""
    out[0] = z[0]
    for i in range(1, z.shape[0]):
        out[i] = z[i] - shear[i] * z[i - 1] if shear[i] != 0.0 else z[i]


@njit(cache=True, error_model="numpy", inline="always")
def shear_gradient(
    gradient: NDArray[np.float64], shear: NDArray[np.float64]
) -> None:  # pragma: no cover - compiled
    """The gradient ``(n,)`` in the plain coordinates turned, in place, into the gradient in
    the sheared ones (:func:`to_sheared`): ``dz_{i-1}`` gains ``-shear[i] dx_i``."""
    for i in range(1, gradient.shape[0]):
        if shear[i] != 0.0:
            gradient[i - 1] -= shear[i] * gradient[i]


@njit(cache=True, error_model="numpy", inline="always")
def fill_neighbours(
    x: NDArray[np.float64], box: RpropBox, points: NDArray[np.float64]
) -> None:  # pragma: no cover - compiled
    """Fill ``points`` ``(2n + 1, n)`` of one start ``x`` ``(n,)``: ``x``, then its ``+h e_i``
    and ``-h e_i`` neighbours clipped into the box."""
    n = x.shape[0]
    for p in range(2 * n + 1):
        points[p] = x
    for i in range(n):
        points[1 + i, i] = sheared_bound(x[i] + box.spacing[i], i, x, box)
        points[1 + n + i, i] = sheared_bound(x[i] - box.spacing[i], i, x, box)


@njit(cache=True, error_model="numpy", inline="always")
def best_start(values: NDArray[np.float64], count: int) -> int:  # pragma: no cover - compiled
    """The best of the first ``count`` starts by ``values[s, 0]`` (a NaN start wins, as in
    argmin)."""
    start = 0
    for s in range(1, count):
        if values[start, 0] != values[start, 0]:
            break
        if values[s, 0] < values[start, 0] or values[s, 0] != values[s, 0]:
            start = s
    return start


@njit(cache=True, error_model="numpy", inline="always")
def rprop_update(
    values: NDArray[np.float64],
    points: NDArray[np.float64],
    x: NDArray[np.float64],
    step: NDArray[np.float64],
    previous_gradient: NDArray[np.float64],
    box: RpropBox,
) -> None:  # pragma: no cover - compiled
    """One iRprop- update of one start's ``x``, ``step`` and ``previous_gradient`` ``(n,)`` in
    place, from its ``values`` ``(2n + 1,)`` at its ``points`` (:func:`fill_neighbours`)."""
    n = x.shape[0]
    for i in range(n):
        # Clipped neighbours sit closer than h: divide by the spacing actually used. It is only
        # zero in a box of zero width, where the floor gives a zero gradient.
        used = points[1 + i, i] - points[1 + n + i, i]
        gradient = (values[1 + i] - values[1 + n + i]) / max(used, 1e-300)
        rprop_move(i, gradient, x, step, previous_gradient, box)


@njit(cache=True, error_model="numpy", inline="always")
def rprop_move(
    i: int,
    gradient: float,
    x: NDArray[np.float64],
    step: NDArray[np.float64],
    previous_gradient: NDArray[np.float64],
    box: RpropBox,
) -> None:  # pragma: no cover - compiled
    """The iRprop- update of variable ``i`` of one start from its ``gradient`` now, in place
    (:func:`rprop_update` from differences, or an analytic gradient)."""
    agreement = gradient * previous_gradient[i]
    if agreement > 0:
        step[i] = min(step[i] * box.eta_plus, box.step_max[i])
    elif agreement < 0:
        step[i] = max(step[i] * box.eta_minus, box.step_min[i])
        gradient = 0.0
    # np.sign: +-1, and zero (or NaN) stays as it is.
    sign = sign_or(gradient, gradient)
    x[i] = sheared_bound(x[i] - sign * step[i], i, x, box)
    previous_gradient[i] = gradient


@njit(cache=True, error_model="numpy")
def _neighbours(
    x: NDArray[np.float64], box: RpropBox, points: NDArray[np.float64]
) -> None:  # pragma: no cover - compiled
    """:func:`fill_neighbours` of every start ``x`` ``(B, S, n)`` into ``points``
    ``(B, S, 2n + 1, n)``."""
    for b in range(x.shape[0]):
        for s in range(x.shape[1]):
            fill_neighbours(x[b, s], box, points[b, s])


@njit(cache=True, error_model="numpy")
def _keep_best(
    values: NDArray[np.float64],
    x: NDArray[np.float64],
    best_x: NDArray[np.float64],
    best_value: NDArray[np.float64],
    best_starts: NDArray[np.int64],
) -> None:  # pragma: no cover - compiled
    """Find each problem's best start now (:func:`best_start`) into ``best_starts``, and update
    the best point ever with it."""
    for b in range(values.shape[0]):
        start = best_start(values[b], values.shape[1])
        best_starts[b] = start
        if values[b, start, 0] < best_value[b]:
            best_value[b] = values[b, start, 0]
            best_x[b] = x[b, start]


@njit(cache=True, error_model="numpy")
def _rprop_step(
    values: NDArray[np.float64],
    points: NDArray[np.float64],
    x: NDArray[np.float64],
    step: NDArray[np.float64],
    previous_gradient: NDArray[np.float64],
    box: RpropBox,
) -> None:  # pragma: no cover - compiled
    """:func:`rprop_update` of every start, in place."""
    for b in range(x.shape[0]):
        for s in range(x.shape[1]):
            rprop_update(
                values[b, s], points[b, s], x[b, s], step[b, s], previous_gradient[b, s], box
            )


def shift_controls(controls: NDArray[np.float64]) -> NDArray[np.float64]:
    """Warm start for the next period: drop the first control, repeat the last.

    Args:
        controls: ``(..., Nc, 3)`` the plan found this period.
    """
    return np.concatenate([controls[..., 1:, :], controls[..., -1:, :]], axis=-2)
