"""The behaviour check: SHA-256 digests of what the env, the experts and a student return.

A refactor that means to keep behaviour proves it with one command::

    python benchmarks/behaviour_digests.py --check

which replays a fixed matrix of episodes and compares, case by case and part by part
(observations, rewards, done flags, infos, snapshots, actions), their digests with the ones stored
in ``benchmarks/behaviour_digests.json``. A change that means to alter behaviour rewrites them with
``--update``, and its commit says why.

``--env-version 2`` replays the same matrix on the previous env version
(:mod:`envs.target_tracking_v2`) against ``benchmarks/behaviour_digests_v2.json``, the digests
stored before v3, and ``--env-version 1`` on :mod:`envs.target_tracking_v1` against
``benchmarks/behaviour_digests_v1.json``, the digests stored before v2: that they still hold
shows that each later version changed nothing but what it says it changed.

The matrix: every scenario registered when the digests were first stored, with random actions and
start jitter; ``team_of_n`` with 1, 2, 3, 5 and 8 robots; contact-heavy episodes (every robot driven
flat out, into walls, mates and the ball); config variants (RTDB latency and drops, termination on
contact, a coarser control period, exact sensing, robots that do not occlude, a smaller
observation); the NMPFC and the potential field on their scenarios; and a committed DAgger student.
From v3 on, the NMPFC on ``ball_random_walk`` too, an episode in which a robot's track is lost and
re-acquired (:attr:`Case.first_version`). Episodes are cut short (``time_limit_s``)
so that episode ends, and the resets after them, fall inside every window.

Digests hash the raw bytes of float64 / float32 / int64 arrays, so they are exact, and they hold on
one machine type: another CPU or another numpy / numba build may round differently in the last bit.
The stored file names the versions and the CPU it was written with. v2's digests have held across
the CPUs tried (v3's filter is v2's arithmetic); v1's do not: its filter calls LAPACK and BLAS,
whose OpenBLAS build picks its kernels by CPU at run time, so its float64 estimates (the snapshots,
and the observations of the noiseless case) differ in the last bits from one CPU model to another. A
digest file therefore keeps one set of digests per CPU model (``by_cpu``): ``--check`` compares with
the set of this CPU where there is one, and ``--update`` writes this CPU's set.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from envs import (
    EVALUATION_START_JITTER_M,
    EnvConfig,
    get_scenario,
    target_tracking_v1,
    target_tracking_v2,
    target_tracking_v3,
)
from envs.config import RewardConfig, RTDBConfig, SensorConfig
from envs.env import TargetTrackingEnv
from envs.files import write_text_atomic

DIGESTS_PATH = Path(__file__).with_name("behaviour_digests.json")
VERSIONS = {1: target_tracking_v1, 2: target_tracking_v2, 3: target_tracking_v3}
"""The env versions the matrix replays on (``--env-version``), by number."""
CURRENT_VERSION = max(VERSIONS)
DIGEST_PATHS = {
    CURRENT_VERSION: DIGESTS_PATH,
    **{
        version: Path(__file__).with_name(f"behaviour_digests_v{version}.json")
        for version in VERSIONS
        if version != CURRENT_VERSION
    },
}
STUDENT_PATH = Path(__file__).resolve().parent.parent / "docs/results/learned/dagger_paper_wall.pt"
PARTS = ("observations", "rewards", "dones", "infos", "snapshots", "actions")

ActionSource = Callable[[TargetTrackingEnv, dict[str, NDArray[np.float32]]], dict[str, Any]]


@dataclass(frozen=True, kw_only=True)
class Case:
    """One replayed run: a scenario, a config, an action source, a seed and a step count."""

    name: str
    scenario: str
    scenario_options: tuple[tuple[str, Any], ...] = ()
    config: EnvConfig | None = None
    actions: str = "random"
    """``random`` (uniform in [-1, 1]), ``flat_out`` (every robot at full speed, turning),
    ``nmpfc``, ``apf`` or ``student``."""
    seed: int = 3
    steps: int = 160
    time_limit_s: float = 4.0
    start_jitter_m: float = EVALUATION_START_JITTER_M
    first_version: int = 1
    """The first env version whose stored digests include the case: the files of older versions
    were written before it joined the matrix, so they do not replay it."""


def _cases() -> list[Case]:
    scenarios = ["paper_wall", "open_field", "moving_target", "moving_obstacles", "cluttered"]
    cases = [Case(name=f"{name}/random", scenario=name) for name in scenarios]
    cases += [
        Case(
            name=f"team_of_n_{n}/random",
            scenario="team_of_n",
            scenario_options=(("n_robots", n),),
        )
        for n in (1, 2, 3, 5, 8)
    ]
    cases += [
        Case(name="paper_wall/flat_out", scenario="paper_wall", actions="flat_out"),
        Case(name="cluttered/flat_out", scenario="cluttered", actions="flat_out"),
        Case(
            name="team_of_n_8/flat_out",
            scenario="team_of_n",
            scenario_options=(("n_robots", 8),),
            actions="flat_out",
        ),
        Case(name="moving_obstacles/flat_out", scenario="moving_obstacles", actions="flat_out"),
    ]
    variants: dict[str, EnvConfig] = {
        "rtdb_latency3_drop02": EnvConfig(rtdb=RTDBConfig(latency_steps=3, drop_probability=0.2)),
        "rtdb_latency0": EnvConfig(rtdb=RTDBConfig(latency_steps=0)),
        "terminate_on_contact": EnvConfig(reward=RewardConfig(terminate_on_contact=True)),
        "period50ms_substeps2": EnvConfig(control_period_s=0.05, physics_substeps=2),
        "no_noise": EnvConfig(sensor=SensorConfig(noise_enabled=False)),
        "robots_do_not_occlude": EnvConfig(sensor=SensorConfig(robots_occlude=False)),
        "small_observation": EnvConfig(max_team_size=4, max_obstacles_observed=4),
    }
    for variant, config in variants.items():
        actions = "flat_out" if variant == "terminate_on_contact" else "random"
        cases.append(
            Case(
                name=f"paper_wall/{variant}", scenario="paper_wall", config=config, actions=actions
            )
        )
    cases += [
        Case(
            name="paper_wall/nmpfc",
            scenario="paper_wall",
            actions="nmpfc",
            time_limit_s=30.0,
            steps=300,
        ),
        Case(
            name="open_field/nmpfc",
            scenario="open_field",
            actions="nmpfc",
            time_limit_s=30.0,
            steps=300,
        ),
        Case(
            name="moving_target/nmpfc",
            scenario="moving_target",
            actions="nmpfc",
            time_limit_s=30.0,
            steps=300,
        ),
        Case(
            name="team_of_n_4/nmpfc",
            scenario="team_of_n",
            scenario_options=(("n_robots", 4),),
            actions="nmpfc",
            time_limit_s=30.0,
            steps=300,
        ),
        Case(
            name="cluttered/nmpfc",
            scenario="cluttered",
            actions="nmpfc",
            time_limit_s=30.0,
            steps=300,
        ),
        Case(  # a robot's track is lost: v3 re-acquires it, v2 does not
            name="ball_random_walk/nmpfc",
            scenario="ball_random_walk",
            actions="nmpfc",
            time_limit_s=30.0,
            steps=300,
            first_version=3,
        ),
        Case(
            name="paper_wall/apf",
            scenario="paper_wall",
            actions="apf",
            time_limit_s=30.0,
            steps=300,
        ),
        Case(
            name="paper_wall/student",
            scenario="paper_wall",
            actions="student",
            time_limit_s=30.0,
            steps=300,
        ),
    ]
    return cases


class _Hashes:
    """One running SHA-256 per part."""

    def __init__(self) -> None:
        self.parts = {part: hashlib.sha256() for part in PARTS}

    def add(self, part: str, value: Any) -> None:
        self.parts[part].update(_canonical(value))

    def hexdigests(self) -> dict[str, str]:
        return {part: h.hexdigest() for part, h in self.parts.items()}


def _canonical(value: Any) -> bytes:
    """Bytes that identify a value exactly: arrays by dtype, shape and raw data; dicts by key."""
    if isinstance(value, dict):
        return (
            b"{"
            + b"".join(repr(key).encode() + b":" + _canonical(value[key]) for key in sorted(value))
            + b"}"
        )
    if isinstance(value, list | tuple):
        return b"[" + b"".join(_canonical(item) for item in value) + b"]"
    if isinstance(value, bool | np.bool_):
        return b"T" if value else b"F"
    if isinstance(value, int | np.integer):
        return b"i" + np.int64(value).tobytes()
    if isinstance(value, float | np.floating):
        return b"f" + np.float64(value).tobytes()
    if isinstance(value, np.ndarray):
        array = np.ascontiguousarray(value)
        return f"{array.dtype.str}{array.shape}".encode() + array.tobytes()
    if isinstance(value, str):
        return b"s" + value.encode()
    if value is None:
        return b"N"
    raise TypeError(f"no canonical bytes for {type(value).__name__}")


def _action_source(case: Case, env: TargetTrackingEnv) -> tuple[ActionSource, Callable[[], None]]:
    """The case's actions, and what to call after every reset (controllers keep warm starts)."""
    agents = env.possible_agents
    if case.actions == "random":
        rng = np.random.default_rng(case.seed + 17)

        def random_actions(env: TargetTrackingEnv, observations: dict) -> dict[str, Any]:
            return {a: rng.uniform(-1.0, 1.0, 3).astype(np.float32) for a in env.agents}

        return random_actions, lambda: None
    if case.actions == "flat_out":
        turn = {a: (0.4 if i % 2 else -0.4) for i, a in enumerate(agents)}

        def flat_out(env: TargetTrackingEnv, observations: dict) -> dict[str, Any]:
            return {a: np.array([1.0, 0.3, turn[a]], np.float32) for a in env.agents}

        return flat_out, lambda: None
    if case.actions == "nmpfc":
        from controllers import NMPFC

        controllers: dict[str, Any] = {a: NMPFC.from_env(env) for a in agents}
    elif case.actions == "apf":
        from controllers import PotentialField

        controllers = {a: PotentialField.from_env(env) for a in agents}
    elif case.actions == "student":
        from baselines import load_policy

        student = load_policy(STUDENT_PATH, env)
        controllers = {a: student for a in agents}
    else:
        raise ValueError(f"Case.actions: unknown action source {case.actions!r}")

    def reset_controllers() -> None:
        for k, controller in enumerate(controllers.values()):
            controller.reset(case.seed + 7919 * k)

    def predicted(env: TargetTrackingEnv, observations: dict) -> dict[str, Any]:
        return {
            a: controllers[a].predict(observations[a], deterministic=True)[0] for a in env.agents
        }

    return predicted, reset_controllers


def _snapshot(env: TargetTrackingEnv) -> dict[str, Any]:
    snapshot = dict(env.snapshot())
    snapshot["polygons"] = [np.asarray(p, dtype=np.float64) for p in snapshot["polygons"]]
    return snapshot


def run_case(case: Case, version: int = CURRENT_VERSION) -> dict[str, Any]:
    """Replay one case on env ``version``: the digest of each part, and how many steps, resets
    and contacts it had."""
    options = dict(case.scenario_options)
    scenario = get_scenario(
        case.scenario,
        **options,
        time_limit_s=case.time_limit_s,
        start_jitter_m=case.start_jitter_m,
    )
    env = VERSIONS[version].parallel_env(scenario=scenario, config=case.config)
    act, reset_controllers = _action_source(case, env)
    hashes = _Hashes()
    seed = case.seed
    observations, infos = env.reset(seed=seed)
    reset_controllers()
    hashes.add("observations", observations)
    hashes.add("infos", infos)
    hashes.add("snapshots", _snapshot(env))
    resets = 0
    contacts = 0
    for _ in range(case.steps):
        actions = act(env, observations)
        hashes.add("actions", {a: np.asarray(v) for a, v in actions.items()})
        observations, rewards, terminations, truncations, infos = env.step(actions)
        hashes.add("observations", observations)
        hashes.add("rewards", rewards)
        hashes.add("dones", [terminations, truncations])
        hashes.add("infos", infos)
        snapshot = _snapshot(env)
        hashes.add("snapshots", snapshot)
        contacts += int(np.sum(snapshot["contacts"]))
        if not env.agents:
            resets += 1
            seed += 1
            observations, infos = env.reset(seed=seed)
            reset_controllers()
            hashes.add("observations", observations)
            hashes.add("infos", infos)
            hashes.add("snapshots", _snapshot(env))
    env.close()
    return {
        **hashes.hexdigests(),
        "steps": case.steps,
        "resets": resets,
        "contact_count": contacts,
    }


def _versions() -> dict[str, str]:
    import numba
    import pymunk

    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "pymunk": pymunk.version,
        "cpu": cpu_model(),
    }


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``; ``platform.processor()`` elsewhere)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def digest_set(stored: dict[str, Any], cpu: str) -> dict[str, Any]:
    """The digests of ``stored`` written on ``cpu``: the file's main set (``cases``,
    ``written_with``) where that was written there or does not name its CPU, else its
    ``by_cpu`` entry for ``cpu``, else the main set."""
    main_set = {"cases": stored.get("cases", {}), "written_with": stored.get("written_with", {})}
    if main_set["written_with"].get("cpu", cpu) == cpu:
        return main_set
    return stored.get("by_cpu", {}).get(cpu, main_set)


def run_all(selected: list[Case], version: int = CURRENT_VERSION) -> dict[str, dict[str, Any]]:
    results = {}
    for case in selected:
        start = time.perf_counter()
        results[case.name] = run_case(case, version)
        row = results[case.name]
        print(
            f"  {case.name:38s} {time.perf_counter() - start:5.1f} s  resets {row['resets']}"
            f"  contacts {row['contact_count']}",
            flush=True,
        )
    return results


def check(results: dict[str, dict[str, Any]], stored: dict[str, Any]) -> list[str]:
    """Lines naming every case and part whose digest differs from the stored one."""
    problems = []
    for name, row in results.items():
        reference = stored["cases"].get(name)
        if reference is None:
            problems.append(f"{name}: no stored digest (run --update to add it)")
            continue
        changed = [part for part in PARTS if row[part] != reference[part]]
        if changed:
            problems.append(f"{name}: changed {', '.join(changed)}")
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--check", action="store_true", help="compare with the stored digests")
    mode.add_argument("--update", action="store_true", help="rewrite the stored digests")
    mode.add_argument("--list", action="store_true", help="list the cases")
    parser.add_argument("--only", default="", help="comma-separated case-name prefixes")
    parser.add_argument(
        "--env-version",
        type=int,
        choices=sorted(VERSIONS),
        default=CURRENT_VERSION,
        help="the env version",
    )
    parser.add_argument(
        "--digests", type=Path, default=None, help="the stored digests (default: the version's)"
    )
    args = parser.parse_args(argv)
    if args.digests is None:
        args.digests = DIGEST_PATHS[args.env_version]

    cases = [case for case in _cases() if case.first_version <= args.env_version]
    if args.only:
        prefixes = tuple(p for p in args.only.split(",") if p)
        cases = [c for c in cases if c.name.startswith(prefixes)]
        if not cases:
            parser.error(f"--only {args.only!r} matches no case")
    if args.list:
        for case in cases:
            print(case.name)
        return 0
    print(f"replaying {len(cases)} cases on env v{args.env_version}")
    results = run_all(cases, args.env_version)
    cpu = cpu_model()
    if args.update:
        stored = json.loads(args.digests.read_text()) if args.digests.exists() else {"cases": {}}
        main_cpu = stored.get("written_with", {}).get("cpu", cpu)
        if not stored["cases"] or main_cpu == cpu:
            target = stored
        else:  # another CPU's digests stay as they are; this CPU's go beside them
            target = stored.setdefault("by_cpu", {}).setdefault(cpu, {"cases": {}})
        target["written_with"] = _versions()
        target["cases"].update(results)
        target["cases"] = dict(sorted(target["cases"].items()))
        write_text_atomic(args.digests, json.dumps(stored, indent=1) + "\n")
        print(f"wrote {len(results)} cases ({cpu}) to {args.digests}")
        return 0
    if not args.digests.exists():
        print(f"no stored digests at {args.digests}: run --update first", file=sys.stderr)
        return 2
    stored = digest_set(json.loads(args.digests.read_text()), cpu)
    problems = check(results, stored)
    if problems:
        print(f"behaviour changed in {len(problems)} of {len(results)} cases:")
        for line in problems:
            print(f"  {line}")
        written = stored.get("written_with", {})
        if written != _versions():
            print(f"  (the digests were written with {written}; this is {_versions()})")
        return 1
    print(f"behaviour unchanged: {len(results)} cases, every part identical")
    return 0


if __name__ == "__main__":
    sys.exit(main())
