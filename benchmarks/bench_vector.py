"""Batched env throughput against VMAS ``navigation`` (3 agents) at the same num_envs, one thread.

Prints figures; asserts nothing. Needs the ``bench`` extra (vmas, torch pinned): ``make
bench-vector`` builds ``.venv-bench`` and runs ``python benchmarks/bench_vector.py``. Without
vmas the VMAS rows are skipped.

For each num_envs: env-steps/s and robot-steps/s of :class:`envs.vector.BatchedTargetTracking`
on open_field (3 robots) and paper_wall (2 robots) under uniform random actions drawn every
step (env v2, the CTE in closed form; and open_field on v1's LAPACK CTE), VMAS navigation (3
agents, LIDAR, torch on CPU, random actions drawn every step) in the same process, and the single
``TargetTrackingEnv`` for reference. Best of ``repeats``. Then
memory per world (RSS of a batch of ``memory_envs`` worlds) and RSS over ``memory_env_steps``
env-steps of open_field at ``memory_run_envs`` worlds (autoresets included), with the rate of
that long run.
"""

from __future__ import annotations

import os

for _variable in (
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "NUMBA_NUM_THREADS",
):
    os.environ.setdefault(_variable, "1")

import gc  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
import tyro  # noqa: E402


@dataclass(frozen=True)
class Args:
    num_envs: tuple[int, ...] = (1, 16, 64, 256, 1024)
    """Batch sizes measured."""
    world_steps: int = 20_000
    """Env-steps (worlds x steps) per measurement, steps clamped to [20, 2000]."""
    repeats: int = 3
    """Timing repeats; the best is reported (the least disturbed by other load)."""
    scenarios: tuple[str, ...] = ("open_field", "paper_wall")
    memory_envs: int = 1024
    """Worlds in the batch whose RSS per world is reported (0 skips it)."""
    memory_run_envs: int = 256
    """Worlds in the long memory run."""
    memory_env_steps: int = 1_000_000
    """Env-steps of the long memory run (0 skips it)."""
    seed: int = 0
    vmas: bool = True
    """Measure VMAS navigation too (skipped if vmas is not installed)."""
    collect_episodes: int = 16
    """Expert episodes collected per ``train collect`` measurement (0 skips them)."""
    collect_num_envs: tuple[int, ...] = (4, 16)
    """Worlds in lockstep for the collection measurements."""
    collect_time_limit_s: float = 10.0
    """Episode length of the collection measurements (s)."""
    interleaved_rounds: int = 0
    """If positive, only this: at ``interleaved_num_envs`` worlds, this many rounds of open_field,
    paper_wall, open_field on v1 (the LAPACK CTE), the single env and VMAS, one after the other
    (``interleaved_steps`` steps each), best of the rounds: on a loaded machine the ratios of
    one such run are fairer than rows measured minutes apart."""
    interleaved_num_envs: int = 256
    interleaved_steps: int = 60


def _rss_mib() -> float:
    with open(f"/proc/{os.getpid()}/statm") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def _steps_for(num_envs: int, world_steps: int) -> int:
    return int(min(2000, max(20, world_steps // num_envs)))


def _ours_rate(
    scenario: str, num_envs: int, steps: int, repeats: int, seed: int, algebra: str = "closed_form"
) -> float:
    from envs.vector import BatchedTargetTracking

    env = BatchedTargetTracking(scenario, num_envs, config=_config(algebra))
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    shape = (num_envs, env.n_robots, 3)
    env.step(rng.uniform(-1.0, 1.0, shape))
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(steps):
            env.step(rng.uniform(-1.0, 1.0, shape))
        best = max(best, num_envs * steps / (time.perf_counter() - start))
    return best


def _config(algebra: str) -> Any:
    """The default config with the CTE's ``algebra`` (``"closed_form"``: v2, ``"lapack"``: v1)."""
    from envs import CTEConfig, EnvConfig

    return EnvConfig(cte=CTEConfig(linear_algebra=algebra))


def _single_rate(scenario: str, steps: int, repeats: int, seed: int) -> float:
    from envs.env import TargetTrackingEnv

    env = TargetTrackingEnv(scenario, config=_config("closed_form"))
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(steps):
            if not env.agents:
                env.reset()
            env.step({a: rng.uniform(-1.0, 1.0, 3) for a in env.agents})
        best = max(best, steps / (time.perf_counter() - start))
    return best


def _vmas_rate(num_envs: int, steps: int, repeats: int, seed: int) -> float:
    import torch
    import vmas

    torch.set_num_threads(1)
    env = vmas.make_env(
        scenario="navigation",
        num_envs=num_envs,
        device="cpu",
        continuous_actions=True,
        seed=seed,
        n_agents=3,
    )
    env.reset()
    generator = torch.Generator().manual_seed(seed)

    def actions() -> list[Any]:
        return [
            (torch.rand((num_envs, 2), generator=generator) * 2.0 - 1.0) * agent.u_range
            for agent in env.agents
        ]

    env.step(actions())
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(steps):
            env.step(actions())
        best = max(best, num_envs * steps / (time.perf_counter() - start))
    return best


def _have_vmas() -> bool:
    try:
        import vmas  # noqa: F401
    except ImportError:
        return False
    return True


def _interleaved(args: Args, with_vmas: bool) -> dict[str, float]:
    e, steps = args.interleaved_num_envs, args.interleaved_steps
    best = dict.fromkeys(("open_field", "paper_wall", "open_field_v1", "single", "vmas"), 0.0)
    for _ in range(args.interleaved_rounds):
        rates = {
            "open_field": _ours_rate("open_field", e, steps, 1, args.seed),
            "paper_wall": _ours_rate("paper_wall", e, steps, 1, args.seed),
            "open_field_v1": _ours_rate("open_field", e, steps, 1, args.seed, algebra="lapack"),
            "single": _single_rate("open_field", 10 * steps, 1, args.seed),
            "vmas": _vmas_rate(e, steps, 1, args.seed) if with_vmas else 0.0,
        }
        best = {key: max(best[key], rates[key]) for key in best}
    print(
        f"interleaved, {args.interleaved_rounds} rounds at {e} worlds, best of each: "
        + ", ".join(f"{key} {rate:.0f}" for key, rate in best.items())
    )
    if with_vmas:
        print(
            f"  open_field / vmas {best['open_field'] / best['vmas']:.2f}x, paper_wall / vmas "
            f"{best['paper_wall'] / best['vmas']:.2f}x, open_field v1 / vmas "
            f"{best['open_field_v1'] / best['vmas']:.2f}x, open_field / single env "
            f"{best['open_field'] / best['single']:.1f}x"
        )
    return best


def main(args: Args) -> dict[str, Any]:
    from envs import get_scenario

    results: dict[str, Any] = {"rates": {}}
    with_vmas = args.vmas and _have_vmas()
    if args.interleaved_rounds > 0:
        results["interleaved"] = _interleaved(args, with_vmas)
        return results
    print(
        f"env-steps/s (robot-steps/s), one thread, random actions, best of {args.repeats}, "
        f"{args.world_steps} env-steps per measurement"
    )
    singles = {name: _single_rate(name, 2000, args.repeats, args.seed) for name in args.scenarios}
    for name, rate in singles.items():
        n = get_scenario(name).n_robots
        print(f"  single TargetTrackingEnv {name:12s} {rate:10.0f} ({rate * n:.0f})")
    results["single"] = singles
    header = f"  {'num_envs':>8s}"
    for name in args.scenarios:
        header += f" {name:>24s}"
    header += f" {'open_field, v1 (LAPACK CTE)':>28s}"
    if with_vmas:
        header += f" {'vmas navigation (3)':>24s}"
        for name in (*args.scenarios, "open_field v1"):
            header += f" {name + ' / vmas':>18s}"
    print(header)
    for num_envs in args.num_envs:
        steps = _steps_for(num_envs, args.world_steps)
        row: dict[str, float] = {}
        line = f"  {num_envs:8d}"
        for name in args.scenarios:
            rate = _ours_rate(name, num_envs, steps, args.repeats, args.seed)
            row[name] = rate
            n = get_scenario(name).n_robots
            line += f" {rate:12.0f} ({rate * n:9.0f})"
        rate = _ours_rate("open_field", num_envs, steps, args.repeats, args.seed, algebra="lapack")
        row["open_field_v1"] = rate
        line += f" {rate:16.0f} ({rate * 3:9.0f})"
        if with_vmas:
            rate = _vmas_rate(num_envs, steps, args.repeats, args.seed)
            row["vmas_navigation"] = rate
            line += f" {rate:12.0f} ({rate * 3:9.0f})"
            for name in (*args.scenarios, "open_field_v1"):
                line += f" {row[name] / rate:17.2f}x"
        print(line, flush=True)
        results["rates"][num_envs] = row
    for name in args.scenarios:
        if 256 in results["rates"]:
            print(
                f"  {name} at 256 worlds / single env: "
                f"{results['rates'][256][name] / singles[name]:.1f}x"
            )

    if args.collect_episodes > 0:
        from baselines import roll_out
        from envs import EnvConfig

        scenario = get_scenario("paper_wall", time_limit_s=args.collect_time_limit_s)
        seeds = list(range(args.collect_episodes))
        roll_out(scenario, EnvConfig(), seeds[:1], num_envs=1)
        roll_out(scenario, EnvConfig(), seeds[:1], num_envs=1, batched_worlds=False)
        print(
            f"train collect (NMPFC labels, paper_wall, {args.collect_episodes} episodes of "
            f"{args.collect_time_limit_s:g} s): transitions/s"
        )
        print(f"  {'num_envs':>8s} {'single envs':>12s} {'batched worlds':>15s} {'ratio':>6s}")
        results["collect"] = {}
        for num_envs in args.collect_num_envs:
            rates = []
            for batched_worlds in (False, True):
                start = time.perf_counter()
                demos = roll_out(
                    scenario,
                    EnvConfig(),
                    seeds,
                    num_envs=num_envs,
                    batched_worlds=batched_worlds,
                )
                rates.append(len(demos) / (time.perf_counter() - start))
            results["collect"][num_envs] = rates
            print(
                f"  {num_envs:8d} {rates[0]:12.0f} {rates[1]:15.0f} {rates[1] / rates[0]:5.2f}x",
                flush=True,
            )

    if args.memory_envs > 0:
        from envs.vector import BatchedTargetTracking

        gc.collect()
        before = _rss_mib()
        env = BatchedTargetTracking("open_field", args.memory_envs)
        env.reset(seed=args.seed)
        rng = np.random.default_rng(args.seed)
        for _ in range(10):
            env.step(rng.uniform(-1.0, 1.0, (args.memory_envs, env.n_robots, 3)))
        gc.collect()
        per_world = (_rss_mib() - before) / args.memory_envs
        results["rss_mib_per_world"] = per_world
        print(
            f"memory: {args.memory_envs} open_field worlds add {per_world * 1024:.0f} KiB RSS "
            f"per world"
        )
        del env
        gc.collect()

    if args.memory_env_steps > 0:
        from envs.vector import BatchedTargetTracking

        num_envs = args.memory_run_envs
        env = BatchedTargetTracking("open_field", num_envs)
        env.reset(seed=args.seed)
        rng = np.random.default_rng(args.seed)
        shape = (num_envs, env.n_robots, 3)
        steps = max(1, args.memory_env_steps // num_envs)
        checkpoints = set(np.linspace(0, steps, 11).astype(int)[1:].tolist())
        print(
            f"memory over {steps * num_envs} env-steps of open_field at {num_envs} worlds "
            f"(each world resets every 750 steps)"
        )
        print(f"  {'env-steps':>10s} {'RSS MiB':>9s}")
        start = time.perf_counter()
        first = last = 0.0
        for step in range(1, steps + 1):
            env.step(rng.uniform(-1.0, 1.0, shape))
            if step in checkpoints:
                last = _rss_mib()
                first = first or last
                print(f"  {step * num_envs:10d} {last:9.1f}", flush=True)
        elapsed = time.perf_counter() - start
        results["long_run_rate"] = steps * num_envs / elapsed
        results["rss_growth_mib"] = last - first
        print(
            f"  RSS growth from the first checkpoint: {last - first:+.1f} MiB; rate over the run, "
            f"resets included: {steps * num_envs / elapsed:.0f} env-steps/s"
        )
    return results


if __name__ == "__main__":
    main(tyro.cli(Args))
