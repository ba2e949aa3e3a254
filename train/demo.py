"""The paper's experiment (section 5, figs. 4-7) with two NMPFC robots on ``paper_wall``.

``python -m train demo --out runs/demo`` (what ``make demo`` runs) writes:

- ``trajectories.png`` (fig. 5): both paths, the wall, the ball, and where robot 1 first sees the
  ball with its own camera (until then it knows the ball only through robot 2 and the RTDB);
- ``cost_terms.png`` (fig. 6): the obstacle term, the mate term and all terms over time, per robot;
- ``distance_det.png`` (fig. 7): distance to the ball and det of the merged covariance;
- ``episode.gif``: the episode rendered; ``summary.json``: the metrics; and prints a short table.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402
from tqdm import tqdm  # noqa: E402

from envs import TERM_KEYS, EnvConfig, target_tracking_v3  # noqa: E402
from envs.env import TargetTrackingEnv  # noqa: E402
from envs.files import check_output_dir, replace_atomically, write_text_atomic  # noqa: E402
from train.evaluation import build_scenario, make_controllers, run_episode  # noqa: E402
from train.metrics import ConvergenceCriteria, EpisodeRecord, summarise  # noqa: E402

ROBOT_COLOURS = (
    "tab:blue",
    "tab:purple",
    "tab:green",
    "tab:red",
    "tab:brown",
    "tab:pink",
    "tab:gray",
    "tab:olive",
)


@dataclass(frozen=True, kw_only=True)
class DemoArgs:
    """Reproduce the paper's experiment and write its figures."""

    out: Path = Path("runs/demo")
    """Output folder."""
    policy: str = "nmpfc"
    """The policy driving both robots (the paper's is nmpfc)."""
    trust_pickle: bool = False
    """Allow policies stored as pickles (SB3 ``.zip`` models, RLlib checkpoint directories),
    which run arbitrary code when loaded: only for files you trust. ``.pt`` checkpoints never
    need it."""
    scenario: str = "paper_wall"
    seed: int = 0
    time_limit_s: float | None = None
    """Episode length (s); None keeps the scenario's (30 s)."""
    gif: bool = True
    """Write episode.gif (the slowest part)."""
    gif_every: int = 3
    """Keep one frame in this many for the GIF (25 Hz / 3 = about 8 fps of sim time)."""
    progress: bool = True
    """Show a progress bar over the episode's steps, and each stage after it, on stderr."""
    env: EnvConfig = field(default_factory=EnvConfig)
    criteria: ConvergenceCriteria = field(default_factory=ConvergenceCriteria)


def demo(args: DemoArgs) -> dict[str, Any]:
    """Run the experiment, write the figures and return the summary."""
    check_output_dir(args.out, "--out")
    scenario = build_scenario(args.scenario, time_limit_s=args.time_limit_s)
    render_mode = "rgb_array" if args.gif else None
    env = target_tracking_v3.parallel_env(
        scenario=scenario, render_mode=render_mode, config=args.env
    )
    controllers = make_controllers(args.policy, env, trust_pickle=args.trust_pickle)
    frames: list[Any] = []
    step = [0]
    bar = tqdm(
        total=env.max_steps + 1,
        desc=f"{args.policy} on {scenario.name}",
        unit="step",
        disable=not args.progress,
        file=sys.stderr,
    )

    def grab(env_: TargetTrackingEnv) -> None:
        if args.gif and step[0] % args.gif_every == 0:
            frame = env_.render()
            assert frame is not None
            frames.append(frame)
        step[0] += 1
        bar.update(1)

    record = run_episode(env, controllers, args.seed, on_step=grab)
    bar.close()
    env.close()
    summary = summarise(record, args.env.reward.cost.desired_distance_m, args.criteria)
    _stage(args, f"writing the figures to {args.out}")
    _plot_trajectories(record, env, args.out / "trajectories.png")
    _plot_cost_terms(record, args.out / "cost_terms.png")
    _plot_distance_det(
        record, args.env.reward.cost.desired_distance_m, args.out / "distance_det.png"
    )
    if args.gif:
        import imageio.v2 as imageio

        _stage(args, f"writing {args.out / 'episode.gif'} ({len(frames)} frames)")
        replace_atomically(
            args.out / "episode.gif",
            lambda temporary: imageio.mimsave(
                temporary, frames, duration=args.gif_every / 25.0, loop=0
            ),
        )
    costs = np.asarray(record.cost_terms)
    ob_index = TERM_KEYS.index("Ob")
    first_seen = _first_seen_s(record)
    result: dict[str, Any] = {
        "policy": args.policy,
        "scenario": scenario.name,
        "seed": args.seed,
        "success": summary.success,
        "converged": summary.converged,
        "time_to_converge_s": summary.time_to_converge_s,
        "distance_error_m": summary.distance_error_m,
        "contacts": summary.contacts,
        "final_distance_m": [float(d) for d in record.distance_m[-1]],
        "final_bearing_gap_deg": _bearing_gap_deg(record.bearing_rad[-1]),
        "min_clearance_to_obstacles_m": _min_obstacle_clearance(record, env),
        "robot_1_first_sees_ball_s": first_seen,
        "obstacle_term_robot_1": {
            "max": float(costs[:, 0, ob_index].max()),
            "final": float(costs[-1, 0, ob_index]),
        },
        "merged_covariance_det": {
            "initial": record.merged_covariance_det[0],
            "final": record.merged_covariance_det[-1],
        },
        "duration_s": len(record.distance_m) * record.period_s - record.period_s,
    }
    write_text_atomic(args.out / "summary.json", json.dumps(result, indent=2) + "\n")
    _print_table(result)
    return result


def _stage(args: DemoArgs, message: str) -> None:
    if args.progress:
        print(message, file=sys.stderr, flush=True)


def _first_seen_s(record: EpisodeRecord) -> float | None:
    seen = np.asarray(record.visible)[:, 0]
    return float(np.argmax(seen) * record.period_s) if seen.any() else None


def _bearing_gap_deg(bearings: NDArray[np.float64]) -> float | None:
    if len(bearings) < 2:
        return None
    gap = np.degrees(np.abs(np.angle(np.exp(1j * (bearings[0] - bearings[1])))))
    return float(gap)


def _static_capsules(env: TargetTrackingEnv) -> NDArray[np.float64]:
    """The scenario's static capsules and those drawn at reset (random discs, maze walls)."""
    drawn = [obstacle.capsules() for obstacle in env.random_discs]
    return np.concatenate([env.scenario.static_capsules(), *drawn], axis=0)


def _min_obstacle_clearance(record: EpisodeRecord, env: TargetTrackingEnv) -> float:
    from envs.geometry import capsule_clearance

    xy = np.asarray(record.robot_xy)
    capsules = _static_capsules(env)
    return float(capsule_clearance(xy, capsules, env.scenario.robot_radius_m).min())


def _draw_scene(ax: Any, env: TargetTrackingEnv) -> None:
    for ax_, ay, bx, by, radius in _static_capsules(env):
        ax.plot(
            [ax_, bx],
            [ay, by],
            color="0.3",
            linewidth=max(1.0, radius * 2 * 72 / 0.5 / 2),
            solid_capstyle="round",
        )
    hx, hy = env.scenario.field_width_m / 2, env.scenario.field_height_m / 2
    ax.set_xlim(-hx, hx)
    ax.set_ylim(-hy, hy)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _first_step_knowledge(record: EpisodeRecord) -> str:
    """Who sees the ball at the first recorded step, for the trajectory plot's title."""
    first = np.asarray(record.visible)[0]
    if not first.any():
        return "nobody sees the ball at first"
    if first[0]:
        return "robot 1 sees the ball from the first step"
    return "robot 1 knows the ball through the RTDB from the first step"


def _plot_trajectories(record: EpisodeRecord, env: TargetTrackingEnv, path: Path) -> None:
    xy = np.asarray(record.robot_xy)
    target = np.asarray(record.target_xy)
    fig, ax = plt.subplots(figsize=(8, 6))
    _draw_scene(ax, env)
    ax.plot(target[:, 0], target[:, 1], color="tab:orange", linewidth=1)
    ax.add_patch(
        plt.Circle(target[-1], env.scenario.target_radius_m, color="tab:orange", label="ball")
    )
    radius = env.scenario.robot_radius_m
    for i in range(xy.shape[1]):
        colour = ROBOT_COLOURS[i % len(ROBOT_COLOURS)]
        ax.plot(xy[:, i, 0], xy[:, i, 1], color=colour, label=f"robot {i + 1} path")
        ax.add_patch(plt.Circle(xy[0, i], radius, fill=False, color=colour, linestyle="--"))
        ax.add_patch(plt.Circle(xy[-1, i], radius, fill=False, color=colour))
    seen = np.asarray(record.visible)[:, 0]
    if seen.any() and not seen[0]:
        k = int(np.argmax(seen))
        ax.plot(
            *xy[k, 0],
            marker="*",
            markersize=14,
            color="gold",
            markeredgecolor="k",
            linestyle="none",
            label=f"robot 1 first sees the ball itself (t = {k * record.period_s:.2f} s)",
        )
    ax.set_title(
        f"Robot trajectories (dashed: start, solid: end); {_first_step_knowledge(record)}",
        fontsize=9,
    )
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    replace_atomically(path, lambda temporary: fig.savefig(temporary, dpi=120))
    plt.close(fig)


def _plot_cost_terms(record: EpisodeRecord, path: Path) -> None:
    costs = np.asarray(record.cost_terms)
    t = np.arange(len(costs)) * record.period_s
    n = costs.shape[1]
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for i in range(n):
        colour = ROBOT_COLOURS[i % len(ROBOT_COLOURS)]
        axes[0].plot(t, costs[:, i, TERM_KEYS.index("Ob")], color=colour, label=f"robot {i + 1}")
        axes[1].plot(t, costs[:, i, TERM_KEYS.index("M")], color=colour, label=f"robot {i + 1}")
    axes[0].set_title("(a) obstacle avoidance term Ob (weighted)")
    axes[1].set_title("(b) mate avoidance term M (weighted)")
    styles = ("-", "--", ":", "-.")
    for k, key in enumerate(TERM_KEYS):
        for i in range(n):
            axes[2].plot(
                t,
                costs[:, i, k],
                color=f"C{k}",
                linestyle=styles[i % len(styles)],
                label=f"{key}, robot {i + 1}" if n <= 2 else (key if i == 0 else None),
            )
    axes[2].set_yscale("symlog", linthresh=1.0)
    axes[2].set_title("(c) all terms (weighted; line style = robot)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.legend(fontsize=7, ncol=4)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    replace_atomically(path, lambda temporary: fig.savefig(temporary, dpi=120))
    plt.close(fig)


def _plot_distance_det(record: EpisodeRecord, desired_distance_m: float, path: Path) -> None:
    distance = np.asarray(record.distance_m)
    t = np.arange(len(distance)) * record.period_s
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for i in range(distance.shape[1]):
        axes[0].plot(
            t, distance[:, i], color=ROBOT_COLOURS[i % len(ROBOT_COLOURS)], label=f"robot {i + 1}"
        )
    axes[0].axhline(desired_distance_m, color="k", linestyle="--", linewidth=1, label="D_val")
    axes[0].set_ylabel("distance to ball (m)")
    axes[0].legend()
    axes[1].semilogy(t, record.merged_covariance_det, color="k")
    axes[1].set_ylabel("det merged covariance (m^4)")
    axes[1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    replace_atomically(path, lambda temporary: fig.savefig(temporary, dpi=120))
    plt.close(fig)


def _print_table(result: dict[str, Any]) -> None:
    rows = [
        ("success", result["success"]),
        ("time to converge (s)", _rounded(result["time_to_converge_s"], 2)),
        ("final distances (m)", ", ".join(f"{d:.3f}" for d in result["final_distance_m"])),
        ("final bearing gap (deg)", _rounded(result["final_bearing_gap_deg"], 1)),
        ("contacts", ", ".join(f"{k} {v}" for k, v in result["contacts"].items())),
        ("min clearance to obstacles (m)", f"{result['min_clearance_to_obstacles_m']:.3f}"),
        ("robot 1 first sees the ball (s)", _rounded(result["robot_1_first_sees_ball_s"], 2)),
        (
            "robot 1 obstacle term max / final",
            (
                f"{result['obstacle_term_robot_1']['max']:.1f} / "
                f"{result['obstacle_term_robot_1']['final']:.1f}"
            ),
        ),
        (
            "det merged cov initial / final (m^4)",
            (
                f"{result['merged_covariance_det']['initial']:.3e} / "
                f"{result['merged_covariance_det']['final']:.3e}"
            ),
        ),
    ]
    width = max(len(k) for k, _ in rows)
    print()
    for key, value in rows:
        print(f"{key:<{width}}  {value}")


def _rounded(value: float | None, digits: int) -> str:
    return "none" if value is None else f"{value:.{digits}f}"
