"""Convergence study of the constrained EKF behind real NGSIM leaders (Monteil et al. 2015, Fig. 2).

    python benchmarks/ekf_convergence.py [--trials 50] [--out-dir outputs/ekf]

For each setting (fixed 0.5 s or random 0.1-1 s observation intervals; every recorded
leader or only oscillating ones; the paper's EKF, the rollout EKF from the observation
pairs alone, or this package's default), 50 synthetic
IDM followers with random true parameters are simulated behind leaders joined from the
real NGSIM I-80 speed profiles, and a filter starting at a random point of the box
estimates their parameters. Prints the fraction of trials whose T and a_max converge
(relative error within 5 % from some observation <= 500 to the end of the 600-observation
run), writes a JSON summary and one convergence figure per setting.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from cpidlm.estimation.convergence import TRUE_BOX, StudyResult, convergence_study
from cpidlm.estimation.ekf import EKFConfig
from cpidlm.physics.idm import PARAM_NAMES, PARAM_UNITS
from cpidlm.physics.synthetic import default_data_root, read_wide_platoon_speeds

CONFIGS = {
    # the paper's filter: trapezoidal observation (eq. 10) in natural coordinates, plain EKF
    "paper": EKFConfig(
        observation="trapezoid",
        coordinates="natural",
        iterations=1,
        observation_std=0.02,
        model_error_std=0.0,
        process_std=3e-3,
        fading_memory=None,
    ),
    # rollout observation from the two measured end states only (leader interpolated)
    "endpoint": EKFConfig(leader_path="interpolated", observation_std=0.01, model_error_std=0.1),
    # rollout observation behind the recorded leader path (exact model), fading, 1 iteration
    "default": EKFConfig(),
}
"""Filter settings compared. The non-paper values (noise levels, random-walk std, fading
memory) were chosen on *tuning* studies with seeds 101 and 102 (30 trials each, oscillating
leaders), never on the evaluation seed (``--seed``, 0 by default)."""


def config_summary(config: EKFConfig) -> dict:
    """The settings of a filter configuration, JSON-friendly."""
    keys = (
        "observation",
        "leader_path",
        "substep",
        "coordinates",
        "projection",
        "iterations",
        "observation_std",
        "model_error_std",
        "process_std",
        "initial_std",
        "fading_memory",
        "fading_threshold",
        "fading_max",
        "standstill_speed",
    )
    return {k: getattr(config, k) for k in keys}


def plot_convergence(result: StudyResult, path: Path, title: str) -> None:
    """Six panels as in Monteil et al. 2015 Fig. 2: each estimate / truth, speed error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    theta = result.history.theta
    ratio = theta / result.true[:, None]
    k = np.arange(theta.shape[1])
    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    for j, (ax, name) in enumerate(zip(axes.flat, PARAM_NAMES, strict=False)):
        ax.plot(k, ratio[:, :, j].T, color="tab:blue", alpha=0.15, lw=0.7)
        ax.plot(k, np.median(ratio[:, :, j], axis=0), color="k", lw=1.5, label="median")
        ax.axhspan(
            1 - result.tolerance,
            1 + result.tolerance,
            color="tab:green",
            alpha=0.2,
            label=f"±{result.tolerance:.0%}",
        )
        ax.axvline(500, color="tab:red", ls="--", lw=0.8)
        conv = result.summary()[f"{name}_converged"]
        ax.set_title(f"({'abcde'[j]}) {name} ({PARAM_UNITS[name]}): converged {conv:.0%}")
        ax.set_ylim(0, 2.5)
        ax.set_xlabel("observation")
        ax.set_ylabel("estimate / true")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    ax = axes.flat[5]
    err = result.speed_error
    ax.semilogy(k[1:], np.median(err, axis=0), color="k", label="median")
    ax.semilogy(k[1:], np.percentile(err, 90, axis=0), color="tab:orange", label="90th pct")
    ax.set_title("(f) one-interval speed error |y - g| (m/s)")
    ax.set_xlabel("observation")
    ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=50)
    parser.add_argument("--observations", type=int, default=600)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out-dir", type=Path, default=Path("outputs/ekf"))
    parser.add_argument("--data-root", type=Path, default=None)
    args = parser.parse_args()
    folder = (args.data_root or default_data_root()) / "ngsim-i80-platoons"
    profiles = [row for arr in read_wide_platoon_speeds(folder) for row in arr]
    args.out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for leaders, min_std in (("oscillating (speed std > 2 m/s)", 2.0), ("all", 0.0)):
        for interval in (0.5, (0.1, 1.0)):
            for name, config in CONFIGS.items():
                result = convergence_study(
                    profiles,
                    n_trials=args.trials,
                    interval=interval,
                    n_observations=args.observations,
                    config=config,
                    seed=args.seed,
                    min_speed_std=min_std,
                )
                s = result.summary()
                label = f"interval {interval} s, {leaders} leaders, {name} EKF"
                kind = "var" if isinstance(interval, tuple) else "fix"
                tag = f"{'osc' if min_std else 'all'}_{kind}_{name}"
                figure = args.out_dir / f"ekf_convergence_{tag}.png"
                rows.append(
                    {
                        "setting": label,
                        "config_name": name,
                        "config": config_summary(config),
                        "seed": args.seed,
                        "n_trials": args.trials,
                        "figure": str(figure),
                        "in_bounds_every_step": result.in_bounds,
                        **result.leader_info,
                        **s,
                    }
                )
                print(
                    f"{label}: T and a_max converged in {s['T_and_a_max_converged']:.0%}"
                    f" of {args.trials} trials (T {s['T_converged']:.0%}, a_max "
                    f"{s['a_max_converged']:.0%}, s0 {s['s0_converged']:.0%}, b "
                    f"{s['b_converged']:.0%}, v0 {s['v0_converged']:.0%}); median final "
                    f"error T {s['T_median_final_rel_error']:.1%}, a_max "
                    f"{s['a_max_median_final_rel_error']:.1%}; inside bounds at every step: "
                    f"{result.in_bounds}"
                )
                plot_convergence(result, figure, label)
    summary = {
        "true_parameter_box": {"low": TRUE_BOX[0], "high": TRUE_BOX[1]},
        "initial_guess": "uniform over the filter bounds (cpidlm.physics.idm defaults)",
        "criterion": "relative error <= 5 % from some observation <= 500 to the end (600)",
        "seed": args.seed,
        "leader_source": str(folder),
        "results": rows,
    }
    (args.out_dir / "ekf_convergence.json").write_text(json.dumps(summary, indent=2, default=str))
    print(f"wrote {args.out_dir}/ekf_convergence.json and figures ekf_convergence_*.png")


if __name__ == "__main__":
    main()
