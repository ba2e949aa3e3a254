"""The scenario registry: named builders of :class:`envs.Scenario`.

To add a scenario, write one module in this package with a function decorated by
:func:`register` that returns a :class:`~envs.scenario.Scenario`, and add a test. Every module
here is imported on first use, and ``tests/envs/test_scenarios.py`` fails if a module registers
nothing.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

from envs.scenario import Scenario

ScenarioBuilder = Callable[..., Scenario]
ScenarioSpec = str | Path | dict[str, Any] | Scenario
"""What the env constructors take as ``scenario`` (see :func:`resolve_scenario`)."""
_REGISTRY: dict[str, ScenarioBuilder] = {}
_MODULE_OF: dict[str, str] = {}
_loaded = False


def register(name: str) -> Callable[[ScenarioBuilder], ScenarioBuilder]:
    """Decorator: register ``builder`` under ``name``."""

    def decorate(builder: ScenarioBuilder) -> ScenarioBuilder:
        if name in _REGISTRY and _REGISTRY[name] is not builder:
            raise ValueError(f"scenario {name!r} is registered twice")
        _REGISTRY[name] = builder
        _MODULE_OF[name] = builder.__module__
        return builder

    return decorate


def _load_all() -> None:
    global _loaded
    if not _loaded:
        for module in pkgutil.iter_modules(__path__):
            importlib.import_module(f"{__name__}.{module.name}")
        _loaded = True


def list_scenarios() -> list[str]:
    """Names of the registered scenarios, sorted."""
    _load_all()
    return sorted(_REGISTRY)


def registered_modules() -> set[str]:
    """Modules that registered at least one scenario."""
    _load_all()
    return set(_MODULE_OF.values())


def get_scenario(name: str, **overrides: Any) -> Scenario:
    """Build the named scenario.

    Keyword arguments that the builder takes (``n_robots`` for ``team_of_n``, say) go to it; the
    others replace fields of the built :class:`Scenario` (``start_jitter_m=0.3``, say).
    """
    _load_all()
    if name not in _REGISTRY:
        raise ValueError(f"unknown scenario {name!r}; registered: {list_scenarios()}")
    builder = _REGISTRY[name]
    builder_params = set(inspect.signature(builder).parameters)
    scenario_fields = {f.name for f in dataclasses.fields(Scenario)}
    unknown = sorted(set(overrides) - builder_params - scenario_fields)
    if unknown:
        raise ValueError(
            f"scenario {name!r} takes no option(s) {unknown}; builder options: "
            f"{sorted(builder_params)}, Scenario fields: {sorted(scenario_fields)}"
        )
    scenario = builder(**{k: v for k, v in overrides.items() if k in builder_params})
    rest = {k: v for k, v in overrides.items() if k not in builder_params}
    return dataclasses.replace(scenario, **rest) if rest else scenario


def resolve_scenario(spec: ScenarioSpec, **overrides: Any) -> Scenario:
    """The scenario a user or a saved spec names, in any form the env constructors take.

    Args:
        spec: a registered name, the path of a scenario JSON file (``.json``), a dict as
            :meth:`Scenario.to_dict` writes it (what Gymnasium and Minari specs store), or a
            :class:`Scenario`.
        **overrides: builder options or Scenario fields, as :func:`get_scenario` takes them;
            builder options (``n_robots``) apply to registered names only.
    """
    if isinstance(spec, Scenario):
        scenario = spec
    elif isinstance(spec, dict):
        scenario = Scenario.from_dict(spec)
    elif isinstance(spec, Path) or (isinstance(spec, str) and spec.endswith(".json")):
        if not Path(spec).is_file():
            raise ValueError(f"scenario file {str(spec)!r} does not exist")
        scenario = Scenario.from_json(spec)
    elif isinstance(spec, str):
        return get_scenario(spec, **overrides)
    else:
        raise ValueError(
            "scenario must be a registered name, a scenario JSON path, a dict or a Scenario, "
            f"got {spec!r}"
        )
    scenario_fields = {f.name for f in dataclasses.fields(Scenario)}
    unknown = sorted(set(overrides) - scenario_fields)
    if unknown:
        raise ValueError(
            f"scenario {scenario.name!r} is not a registered builder, so it takes no option(s) "
            f"{unknown}; Scenario fields: {sorted(scenario_fields)}"
        )
    return dataclasses.replace(scenario, **overrides) if overrides else scenario
