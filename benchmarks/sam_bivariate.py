"""Does SAM orient a single non-linear edge x -> y? One pair per mechanism and seed.

    python benchmarks/sam_bivariate.py                            # config defaults, 2 runs
    python benchmarks/sam_bivariate.py --set generator_noise=additive --nruns 8
    python benchmarks/sam_bivariate.py --benefits 0.5 --set objective=residual

Each pair is ``y = w f(x) + s N`` with ``x ~ N(0, 1)``, ``f`` one of the mechanisms of
``cpidlm/causal/synthetic_dags.py``, ``w`` in [0.7, 1.5] and ``s`` in [0.3, 0.6]. The
effect is the first column for every other seed, so the column order cannot help. A pair
counts as oriented right when the forward strength exceeds the reverse one. Seeds 1000+
are disjoint from the graph sets of ``benchmarks/sam_recovery.py``.

``--benefits P`` does not learn gates: it holds every gate at probability ``P`` and
prints how much each direction's gate lowers its generator's loss (nats;
``cpidlm.causal.sam.gate_benefits``). The gate updates can only orient an edge right
when the forward benefit is the larger one.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from cpidlm.causal.recovery import (
    add_sam_settings_argument,
    default_sam_config,
    parse_overrides,
)
from cpidlm.causal.sam import fit_sam, gate_benefits
from cpidlm.causal.synthetic_dags import MECHANISMS


def pair(kind: str, seed: int, n: int = 2000) -> tuple[np.ndarray, bool]:
    """Samples (n, 2) of ``x -> y`` and whether the cause is column 0."""
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(n)
    noise, weight = rng.uniform(0.3, 0.6), rng.uniform(0.7, 1.5)
    y = weight * MECHANISMS[kind](x) + noise * rng.standard_normal(n)
    cause_first = seed % 2 == 1
    return np.column_stack([x, y] if cause_first else [y, x]), cause_first


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--nruns", type=int, default=2)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1000, 1001])
    parser.add_argument(
        "--benefits",
        type=float,
        default=None,
        metavar="P",
        help="print the gate benefits with all gates held at P instead",
    )
    add_sam_settings_argument(parser)
    args = parser.parse_args(argv)
    overrides = parse_overrides(args.set)
    cfg = default_sam_config({"n_samples": None, **overrides, "nruns": args.nruns})
    what = (
        "nruns = " + str(cfg.nruns)
        if args.benefits is None
        else (f"gate benefits (nats) with every gate held at P = {args.benefits}")
    )
    print(f"SAM overrides: {overrides or 'none'}, {what}\n")
    print("| mechanism | seed | forward | reverse | oriented right |")
    print("|---|---|---|---|---|")
    started, right = time.perf_counter(), []
    for kind in MECHANISMS:
        for seed in args.seeds:
            samples, cause_first = pair(kind, seed)
            if args.benefits is None:
                m = fit_sam(samples, ["a", "b"], cfg).matrix
            else:
                m = gate_benefits(samples, cfg, args.benefits)
            forward, reverse = (m[0, 1], m[1, 0]) if cause_first else (m[1, 0], m[0, 1])
            right.append(forward > reverse)
            print(f"| {kind} | {seed} | {forward:.3f} | {reverse:.3f} | {right[-1]} |", flush=True)
    print(f"\nOriented right: {sum(right)} of {len(right)} ({time.perf_counter() - started:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
