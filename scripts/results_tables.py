"""The tables and generated statements of RESULTS.md, from the CSV tables that
``evaluate.py`` writes (one ``<metric>.csv`` per evaluation folder: a ``model`` index, one
column per horizon and its ``<column> std`` over seeds; ``runs.csv`` lists the runs)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd


def read_table(eval_dir: Path, name: str) -> tuple[pd.DataFrame, pd.DataFrame | None]:
    """Mean and (where present) std columns of one CSV table written by evaluate.py."""
    df = pd.read_csv(eval_dir / f"{name}.csv", index_col=0)
    std_cols = [c for c in df.columns if c.endswith(" std")]
    mean = df[[c for c in df.columns if c not in std_cols]]
    if not std_cols:
        return mean, None
    std = df[std_cols].copy()
    std.columns = [c[: -len(" std")] for c in std_cols]
    return mean, std


def cell(mean: float, std: float | None, digits: int = 3) -> str:
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "-"
    if std is None or (isinstance(std, float) and math.isnan(std)):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def run_counts(eval_dir: Path) -> dict[str, int]:
    path = eval_dir / "runs.csv"
    if not path.exists():
        return {}
    runs = pd.read_csv(path)
    counts = runs.groupby("model").size().to_dict()
    # a branch-alone row (eval.branches) comes from the runs of its model
    for model, n in list(counts.items()):
        for branch in ("physics", "data"):
            counts[f"{model} ({branch} branch)"] = n
    return counts


ORDER: list[str] = []  # row order of every table (cpidlm/configs/results.yaml: model_order)


def ordered(models) -> list[str]:
    """Models in ``ORDER`` first, in that order, then any others as they came."""
    models = list(models)
    return [m for m in ORDER if m in models] + [m for m in models if m not in ORDER]


def is_branch_row(name: str) -> bool:
    """A branch-alone row (``eval.branches``): ``<model> (physics branch)``."""
    return str(name).endswith(" branch)")


def metric_table(
    eval_dir: Path,
    metric: str,
    columns: Sequence[str],
    digits: int = 3,
    counts: bool = True,
    branches: bool = True,
) -> str:
    """One metric of an evaluation folder as a Markdown table, rows in ``ORDER``;
    ``branches=False`` leaves out the branch-alone rows."""
    mean, std = read_table(eval_dir, metric)
    if not branches:
        mean = mean.loc[[m for m in mean.index if not is_branch_row(m)]]
    counts = run_counts(eval_dir) if counts else {}
    missing = [c for c in columns if c not in mean.columns]
    if missing:
        raise SystemExit(f"{eval_dir / (metric + '.csv')}: no columns {missing}")
    # the seeds column only where there are runs (runs.csv); references have none
    header = ["model", "seeds", *columns] if counts else ["model", *columns]
    rows = []
    for model in ordered(mean.index):
        s = std.loc[model] if std is not None else None
        cells = [
            cell(mean.loc[model, c], None if s is None else s.get(c, float("nan")), digits)
            for c in columns
        ]
        rows.append([model, str(counts.get(model, "ref")), *cells] if counts else [model, *cells])
    return markdown_table(header, rows)


def comparison(
    eval_dir: Path, spec: Mapping[str, Any], digits: int = 3, brief: bool = False
) -> str:
    """Which models have a lower mean than ``spec['model']`` in each column, and whether
    the model is below every other one beyond the seed spread: sentences generated from
    the table, so the claim cannot drift from the numbers.

    The margin to the next-best other model (its own branch and ensemble rows are not
    other models) is judged against their pooled seed standard deviation, as the
    ablations are (:func:`margin_verdict`). Rows without training seeds (the reference
    rows, and ``spec['deterministic']``, e.g. the calibrated IDM) have no spread; any
    other single-seed row leaves the margin unjudged. ``spec['same_as']`` names rows that
    are the model's own configuration under another name (not other models either).
    ``brief``: without the per-column margin lines (RESULTS.md; the log has them)."""
    mean, std = read_table(eval_dir, spec["metric"])
    counts = run_counts(eval_dir)
    model = spec["model"]
    fixed = set(spec.get("deterministic", []))
    itself = {model, *spec.get("same_as", [])}
    others = [m for m in mean.index if m not in itself and not str(m).startswith(f"{model} (")]

    def seed_std(name: str, column: str) -> float:
        if name in fixed or name not in counts:  # no training seeds: nothing varies
            return 0.0
        return float(std.loc[name, column]) if std is not None else math.nan

    lines, beyond, not_beyond = [], [], []
    for c in spec["columns"]:
        ours = mean.loc[model, c]
        better = mean[c][mean[c] < ours].sort_values()
        if better.empty:
            lines.append(f"- {c}: {model} {ours:.{digits}f} is the lowest of all rows.")
        else:
            listed = ", ".join(f"{m} {v:.{digits}f}" for m, v in better.items())
            lines.append(f"- {c}: {model} {ours:.{digits}f}; lower: {listed}.")
        nearest = mean.loc[others, c].sort_values()
        if nearest.empty:
            continue
        rival, theirs = nearest.index[0], float(nearest.iloc[0])
        diff = theirs - float(ours)
        spread = math.sqrt((seed_std(model, c) ** 2 + seed_std(rival, c) ** 2) / 2)
        verdict = margin_verdict(diff, spread)
        said = {
            "helps": f"{model} lower beyond the seed spread",
            "hurts": f"{model} higher beyond the seed spread",
        }.get(verdict, verdict)
        if not brief:
            lines.append(
                f"  Next-best other model: {rival} {theirs:.{digits}f} ({diff:+.{digits}f}, "
                f"pooled seed spread {spread:.{digits}f}): {said}."
            )
        (beyond if verdict == "helps" else not_beyond).append(c)
    what = spec["metric"].replace("_", " ")
    summary = [
        f"{model} is below every other model beyond the seed spread at: "
        f"{', '.join(beyond) or 'none of these columns'}"
        + (f"; not at: {', '.join(not_beyond)}." if not_beyond else ".")
    ]
    return "\n".join(
        [f"Where {model} stands ({what}, mean over its seeds):", "", *lines, "", *summary]
    )


def margin_verdict(diff: float, spread: float) -> str:
    """``diff`` = ablation mean - reference mean (positive: the reference is better)
    against the pooled seed standard deviation ``spread``."""
    if math.isnan(spread):
        return "one seed: not judged"
    if diff > spread:
        return "helps"
    if diff < -spread:
        return "hurts"
    return "within seed spread"


def ablation_statement(eval_dir: Path, spec: Mapping[str, Any], digits: int = 3) -> str:
    """What each ablated part is worth, generated from the table: per column, the
    ablation's mean minus the full model's (positive: the part helps) against the pooled
    standard deviation over seeds, sqrt((s_full^2 + s_ablation^2) / 2); the part helps
    (or hurts) where the difference exceeds it, else it is within the seed spread."""
    mean, std = read_table(eval_dir, spec["metric"])
    counts = run_counts(eval_dir)
    columns = spec["columns"]
    rows, lines = [], []
    for reference, ablation, part in spec["pairs"]:
        if reference not in mean.index or ablation not in mean.index:
            rows.append([part, f"{ablation} vs {reference}", *["not run"] * len(columns)])
            continue
        verdicts = {}
        cells = []
        for c in columns:
            diff = float(mean.loc[ablation, c] - mean.loc[reference, c])
            s_ref = float(std.loc[reference, c]) if std is not None else math.nan
            s_abl = float(std.loc[ablation, c]) if std is not None else math.nan
            spread = math.sqrt((s_ref**2 + s_abl**2) / 2)
            verdicts[c] = margin_verdict(diff, spread)
            cells.append(f"{diff:+.{digits}f} ({spread:.{digits}f}): {verdicts[c]}")
        n = f"{counts.get(reference, '?')} / {counts.get(ablation, '?')}"
        rows.append([part, f"{ablation} vs {reference} ({n} seeds)", *cells])
        by_verdict: dict[str, list[str]] = {}
        for c, v in verdicts.items():
            by_verdict.setdefault(v, []).append(c)
        said = "; ".join(f"{v} at {', '.join(cs)}" for v, cs in by_verdict.items())
        lines.append(f"- {part} ({reference} against {ablation}): {said}.")
    what = spec["metric"].replace("_", " ")
    table = markdown_table(["part", "models", *columns], rows)
    return "\n".join(
        [
            f"What the ablations say ({what}: ablation mean - full mean, and in brackets the "
            "pooled seed standard deviation; a part helps where the difference exceeds it):",
            "",
            table,
            "",
            *lines,
        ]
    )


def _is_other_model(name: str, model: str, references: Sequence[str]) -> bool:
    """A trained model other than ``model``: not a reference row, not ``model`` itself and
    not a branch-alone or seed-ensemble row (of any model)."""
    return name != model and name not in references and "(" not in name


def headline_rows(eval_dir: Path, spec: Mapping[str, Any], label: str) -> list[list[str]]:
    """The headline rows of one evaluation folder: ``spec['model']``, the best other
    trained model per column (named in its cell), then ``spec['references']``; the seeds
    column counts training runs ("ref" for rows without any, several counts when the
    best other model differs between columns)."""
    mean, std = read_table(eval_dir, spec.get("metric", "speed_rmse"))
    counts = run_counts(eval_dir)
    columns, model, refs = spec["columns"], spec["model"], spec["references"]
    digits = spec.get("digits", 3)

    def value(name: str, column: str) -> str:
        s = None if std is None else std.loc[name].get(column, float("nan"))
        return cell(mean.loc[name, column], s, digits)

    others = [m for m in mean.index if _is_other_model(str(m), model, refs)]
    best = [str(mean.loc[others, c].idxmin()) for c in columns] if others else []
    rows = []
    if model in mean.index:
        rows.append(
            [label, model, str(counts.get(model, "ref")), *(value(model, c) for c in columns)]
        )
    if best:
        seeds = "/".join(dict.fromkeys(str(counts.get(b, "ref")) for b in best))
        cells = [f"{value(b, c)} ({b})" for b, c in zip(best, columns, strict=True)]
        rows.append([label, "best other model", seeds, *cells])
    for ref in refs:
        if ref in mean.index:
            rows.append(
                [label, ref, str(counts.get(ref, "ref")), *(value(ref, c) for c in columns)]
            )
    return rows


def headline(runs_root: Path, spec: Mapping[str, Any]) -> str:
    """The first screen's table: for each set of ``spec['sets']`` (an evaluation folder
    under ``runs_root`` and its label) the rows of :func:`headline_rows`; a set without its
    folder says so. Then the generated sentence on ``spec['claim']``: the model's means
    at the claim's columns against the reference values it names."""
    columns = spec["columns"]
    rows = []
    for entry in spec["sets"]:
        eval_dir = runs_root / entry["eval_dir"]
        if not (eval_dir / "provenance.json").exists():
            rows.append([entry["label"], "not run yet", "", *[""] * len(columns)])
            continue
        rows += headline_rows(eval_dir, spec, entry["label"])
    parts = [markdown_table(["set", "model", "seeds", *columns], rows), ""]
    claim = spec.get("claim")
    if claim and (runs_root / claim["eval_dir"] / "provenance.json").exists():
        mean, std = read_table(runs_root / claim["eval_dir"], claim.get("metric", "speed_rmse"))
        model, digits = spec["model"], claim.get("digits", 4)
        said = []
        for column, theirs in claim["reference"].items():
            ours = float(mean.loc[model, column])
            s = None if std is None else float(std.loc[model, column])
            side = "at or below" if ours <= theirs else "above"
            said.append(f"{column}: {cell(ours, s, digits)}, {side} {theirs}")
        parts += [f"{claim['text']} {model}: " + "; ".join(said) + ".", ""]
    return "\n".join(parts).rstrip()
