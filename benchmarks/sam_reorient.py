"""The orientation step (``reorient``) applied to SAM matrices a benchmark run saved.

    python benchmarks/sam_reorient.py results/causal/sam_recovery_final_holdout/sam_recovery.json
    python benchmarks/sam_reorient.py <json> --set reorient=hsic --out results/causal/<name>
    python benchmarks/sam_reorient.py --true-skeleton dense_dev --true-skeleton dense_dev_extra

The step runs after SAM's runs on their average only, so it can be judged on the
matrices of an earlier ``benchmarks/sam_recovery.py`` run (saved with ``reorient: none``)
and the regenerated samples (same seeds): ``cpidlm.causal.recovery.reorient_saved_rows``.
Prints, per graph set of the JSON, the table with the step and the table of SAM's own
orientation; ``--out`` also writes them (and the matrices as JSON). ``--true-skeleton``
orients the true skeletons of a graph set instead (no SAM matrix: the step alone).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from cpidlm.causal.recovery import (
    DENSE_GRAPH_SETS,
    GRAPH_SETS,
    add_sam_settings_argument,
    default_sam_config,
    format_table,
    parse_overrides,
    reorient_saved_rows,
    true_skeleton_rows,
)
from cpidlm.reporting import git_revision


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "matrices", type=Path, nargs="?", help="sam_recovery.json of a reorient: none run"
    )
    parser.add_argument(
        "--true-skeleton",
        action="append",
        default=[],
        metavar="SET",
        choices=[*GRAPH_SETS, *DENSE_GRAPH_SETS],
        help="orient the true skeletons of this graph set",
    )
    add_sam_settings_argument(parser)
    parser.add_argument("--out", type=Path, default=None, help="folder for tables and JSON")
    args = parser.parse_args(argv)
    if (args.matrices is None) == (not args.true_skeleton):
        raise SystemExit("give either a sam_recovery.json or --true-skeleton SET")
    if args.matrices is None:
        sets = {**GRAPH_SETS, **DENSE_GRAPH_SETS}
        saved = {
            "config": {},
            "git_revision": "(true skeletons)",
            "results": {
                name: true_skeleton_rows(sets[name], dense=name in DENSE_GRAPH_SETS)
                for name in args.true_skeleton
            },
        }
    else:
        saved = json.loads(args.matrices.read_text())
    if saved["config"].get("reorient", "none") != "none":
        raise SystemExit(f"{args.matrices}: its matrices are already reoriented")
    # the SAM settings of the saved run, the orientation step's from the config (--set)
    step = {"n_samples": None, **parse_overrides(args.set)}
    base = {k: v for k, v in saved["config"].items() if k != "reorient"}
    cfg = default_sam_config({**base, **step})
    revision = git_revision()
    command = "python benchmarks/sam_reorient.py " + " ".join(argv or sys.argv[1:])
    source = (
        f"SAM matrices of git {saved.get('git_revision')} ({args.matrices.as_posix()})"
        if args.matrices is not None
        else "the true skeletons (no SAM run)"
    )
    blocks = [
        f"Command: `{command.strip()}` (git {revision}); {source}, reorient = {cfg.reorient}",
        "",
    ]
    results = {}
    for name, rows in saved["results"].items():
        out = reorient_saved_rows(rows, cfg, dense=name in DENSE_GRAPH_SETS)
        title = f"{name}, SAM nruns = {cfg.nruns}, threshold = {cfg.threshold}"
        sam_rows = [{"graph": r["graph"], "d": r["d"], **r["sam_scores"]} for r in out]
        if args.matrices is None:
            title = f"{name}, true skeletons"
        blocks += [format_table(out, f"{title}, reorient: {cfg.reorient} (s: the step's time)"), ""]
        if args.matrices is not None:
            own = format_table(sam_rows, f"{title}, SAM's own orientation (reorient: none)")
            blocks += [own, ""]
        results[name] = [
            {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in r.items()} for r in out
        ]
    print("\n".join(blocks), flush=True)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "sam_reorient.md").write_text("\n".join(blocks))
        doc = {
            "config": cfg.to_dict(),
            "git_revision": revision,
            "sam_matrices": args.matrices.as_posix() if args.matrices else None,
            "results": results,
        }
        (args.out / "sam_reorient.json").write_text(json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
