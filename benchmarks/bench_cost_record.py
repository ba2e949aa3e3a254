"""How to hand typed parameters to numba kernels: the measurement behind ``envs.cost.COST_RECORD``.

The cost's parameters (weights, distances, noise coefficients, flags) are read by compiled
kernels called thousands of times per solve, so what a call costs to dispatch matters. This
script compiles the same two-field read behind each way of passing a parameter set and prints,
for each, the first call (compilation) and the mean dispatch cost of a call from Python:

- a flat float64 array read by position (what ``team_constants`` was: fast, but magic offsets);
- a one-element numpy structured array, fields read by name (the choice);
- a numpy record scalar (``array[0]`` passed from Python);
- a NamedTuple of scalars and an array (numba types it field by field on every call);
- a numba structref and a jitclass (objects boxed and typed in Python on every call; functions
  taking a jitclass cannot be cached either).

Figures are printed, never asserted. Run: ``.venv/bin/python benchmarks/bench_cost_record.py
[--calls 200000]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from numba import njit, types
from numba.experimental import jitclass, structref

RECORD = np.dtype(
    [("weights", np.float64, (7,)), ("desired_distance_m", np.float64)]
    + [(f"field_{k}", np.float64) for k in range(12)],
    align=True,
)


class Parameters(NamedTuple):
    desired_distance_m: float
    weight: float
    coefficients: np.ndarray


@structref.register
class _ParametersType(types.StructRef):
    def preprocess_fields(self, fields: Any) -> Any:
        return tuple((name, types.unliteral(kind)) for name, kind in fields)


class ParametersRef(structref.StructRefProxy):
    """The parameters as a numba structref."""


structref.define_proxy(ParametersRef, _ParametersType, ["desired_distance_m", "weight"])


@jitclass([("desired_distance_m", types.float64), ("weight", types.float64)])
class ParametersClass:
    def __init__(self, desired_distance_m: float, weight: float) -> None:
        self.desired_distance_m = desired_distance_m
        self.weight = weight


@njit
def _flat(p: Any, x: float) -> float:  # pragma: no cover - compiled
    return p[7] * x + p[0]


@njit
def _structured(p: Any, x: float) -> float:  # pragma: no cover - compiled
    fields = p[0]
    return fields.desired_distance_m * x + fields.weights[0]


@njit
def _record(p: Any, x: float) -> float:  # pragma: no cover - compiled
    return p.desired_distance_m * x + p.weights[0]


@njit
def _attributes(p: Any, x: float) -> float:  # pragma: no cover - compiled
    return p.desired_distance_m * x + p.weight


def measure(call: Callable[[Any, float], float], argument: Any, calls: int) -> tuple[float, float]:
    """First call (ms, compilation included) and the mean of ``calls`` calls after it (ns)."""
    start = time.perf_counter()
    call(argument, 1.0)
    first_ms = (time.perf_counter() - start) * 1e3
    start = time.perf_counter()
    for _ in range(calls):
        call(argument, 1.0)
    return first_ms, (time.perf_counter() - start) / calls * 1e9


def main(args: argparse.Namespace) -> dict[str, tuple[float, float]]:
    structured = np.zeros(1, dtype=RECORD)
    structured[0]["desired_distance_m"] = 1.0
    cases: list[tuple[str, Callable[[Any, float], float], Any]] = [
        ("flat float64 array, by position", _flat, np.ones(24)),
        ("structured array of one record", _structured, structured),
        ("record scalar", _record, structured[0]),
        ("NamedTuple", _attributes, Parameters(1.0, 2.0, np.ones(4))),
        ("structref", _attributes, ParametersRef(1.0, 2.0)),
        ("jitclass", _attributes, ParametersClass(1.0, 2.0)),
    ]
    figures = {}
    for name, call, argument in cases:
        # _attributes compiles once per argument type: each case pays its own compilation.
        figures[name] = first_ms, call_ns = measure(call, argument, args.calls)
        print(f"{name:34s} first call {first_ms:7.1f} ms, then {call_ns:6.0f} ns per call")
    return figures


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=200_000)
    main(parser.parse_args())
