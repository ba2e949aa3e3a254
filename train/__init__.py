"""Command-line entry points (``nmpfc-tracking``, ``python -m train``); see ``train.__main__``.

The project's top-level package names (``envs``, ``controllers``, ``baselines``, ``train``) are
short, and PyPI has an unrelated ``envs``: :func:`check_package_names` says so clearly instead of
failing later on a missing name.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

DISTRIBUTION = "nmpfc-tracking"
OWN_PACKAGES = ("envs", "controllers", "baselines")
OWNER_LINE = f'__distribution__ = "{DISTRIBUTION}"'
"""The line every one of our packages' ``__init__.py`` carries (read as text, not imported)."""


def check_package_names() -> None:
    """Raise ``ImportError`` naming the culprit if a top-level name we need is not ours.

    Cheap (reads three small files; imports nothing), so the command line runs it first.
    """
    for name in OWN_PACKAGES:
        spec = importlib.util.find_spec(name)
        origin = None if spec is None else spec.origin
        if origin is not None and Path(origin).name == "__init__.py":
            if OWNER_LINE in Path(origin).read_text(encoding="utf-8", errors="replace"):
                continue
        raise ImportError(_name_taken_message(name, origin))


def _name_taken_message(name: str, origin: str | None) -> str:
    if origin is None:
        return (
            f"the package {name!r} of {DISTRIBUTION} is not importable: install the project "
            "(pip install -e . in its folder)"
        )
    from importlib.metadata import packages_distributions

    others = sorted(set(packages_distributions().get(name, [])) - {DISTRIBUTION})
    culprit = f"the PyPI package(s) {others}" if others else f"the module at {origin}"
    return (
        f"the top-level name {name!r} is taken by {culprit}, not by {DISTRIBUTION}; "
        f"uninstall it (pip uninstall {others[0] if others else name}) or rename the local "
        f"module, then reinstall {DISTRIBUTION} (pip install --force-reinstall -e .)"
    )
