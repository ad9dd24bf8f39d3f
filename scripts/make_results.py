"""Write RESULTS.md and docs/experiment_log.md from the evaluation folders that
``evaluate.py`` wrote.

    python scripts/make_results.py            # from the copies committed under results/runs/
    python scripts/make_results.py --collect  # first copy them from multirun/ and outputs/

RESULTS.md is for a reader: the headline table first, then the final sections (their
tables, figures and generated statements), then a list of the validation choices and
superseded configurations. docs/experiment_log.md holds every section in full, with its
command, provenance, training times and evaluation config; each section carries its
status (``final``, ``validation`` or ``superseded``, required in the config).

Which tables go in, and from which folders, is ``cpidlm/configs/results.yaml``. Every number
comes from the CSV tables of those folders; their ``provenance.json`` gives the command,
git revision, data fingerprint and config, ``runs.csv`` the runs, and each run's
``train_summary.json`` its training time. RESULTS.md is built from copies of exactly
these files under ``results/runs/<folder>`` (a few kB per folder, committed), so a fresh
clone, which has no ``multirun/`` or ``outputs/``, rebuilds it byte for byte;
``--collect`` refreshes the copies from the folders the commands wrote. A section whose
folder has no copy is listed as not yet run, with the command that makes it, rather than
left out silently.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as `python scripts/make_results.py` from any folder
    sys.path.insert(0, str(ROOT))

from scripts.results_tables import (  # noqa: E402
    ORDER,
    ablation_statement,
    cell,
    comparison,
    headline,
    is_branch_row,
    markdown_table,
    metric_table,
    ordered,
    read_table,
)

FIGURES = ROOT / "results"  # figure copies that RESULTS.md links to
RUNS = ROOT / "results" / "runs"  # the committed copies of what RESULTS.md reads
LOG = Path("docs") / "experiment_log.md"  # the full record, relative to the repository
STATUS = {
    "final": "final",
    "validation": "validation choice (validation platoons only)",
    "superseded": "superseded (an earlier configuration)",
}


def training_times(eval_dir: Path) -> str:
    """Per model: runs, setup (in the run, and what its cached parts took to compute),
    training wall time, epochs, throughput (mean ± std over runs)."""
    runs = pd.read_csv(eval_dir / "runs.csv")
    records = []
    for row in runs.itertuples(index=False):
        summary_path = RUNS / row.run / "train_summary.json"
        if not summary_path.exists():  # a model fitted without gradient training (idm)
            records.append({"model": row.model, "wall_time_s": float("nan")})
            continue
        s = json.loads(summary_path.read_text())
        setup = s.get("setup", {})  # runs before setup times were recorded have none
        records.append(
            {
                "model": row.model,
                "wall_time_s": s["wall_time_s"],
                "epochs": s["epochs_run"],
                "best_epoch": s["best_epoch"],
                "windows_per_s": s["train_windows_per_s"],
                "setup_s": setup.get("wall_s", float("nan")),
                "computed": _computed_setup(setup),
            }
        )
    df = pd.DataFrame(records)
    rows = []
    groups = dict(list(df.groupby("model", sort=False)))
    for model in ordered(groups):
        g = groups[model]
        if g["wall_time_s"].isna().all():
            rows.append(
                [model, str(len(g)), "", "", "no gradient training (fitted in setup)", "", ""]
            )
            continue
        std = g.std(numeric_only=True) if len(g) > 1 else {}
        mean = g.mean(numeric_only=True)
        computed = sorted({c for c in g["computed"] if c})
        rows.append(
            [
                model,
                str(len(g)),
                cell(mean["setup_s"], std.get("setup_s"), 0),
                "; ".join(computed) or "-",
                cell(mean["wall_time_s"], std.get("wall_time_s"), 0),
                ", ".join(str(int(e)) for e in g["epochs"]),
                cell(mean["windows_per_s"], std.get("windows_per_s"), 0),
            ]
        )
    header = [
        "model",
        "runs",
        "setup in the run, s",
        "setup parts when computed, s",
        "training wall time, s",
        "epochs run",
        "training windows/s",
    ]
    return markdown_table(header, rows)


def _computed_setup(setup: Mapping[str, Any]) -> str:
    """What the setup's cached parts took to compute (SAM, the IDM calibration)."""
    parts = []
    for key, label in (("sam_computed_s", "SAM"), ("calibration_computed_s", "calibration")):
        if key in setup:
            parts.append(f"{label} {setup[key]:.0f}")
    return ", ".join(parts)


def provenance_block(eval_dir: Path) -> str:
    prov = json.loads((eval_dir / "provenance.json").read_text())
    keep = ("command", "git_revision", "data_fingerprint", "windows", "windows per regime")
    lines = []
    for key in keep:
        if key in prov:
            value = prov[key]
            lines.append(f"- {key.replace('_', ' ')}: `{value}`")
    for key in ("leader model (eq. 1)", "history inputs", "regime selection", "regime rule"):
        if key in prov:
            lines.append(f"- {key}: {prov[key]}")
    horizon = prov.get("training horizon")  # what the evaluated runs were trained on
    if isinstance(horizon, list):
        lines += ["- training horizon:", *(f"  - {h}" for h in horizon)]
    elif horizon:
        lines.append(f"- training horizon: {horizon}")
    lines += [
        "",
        "<details><summary>evaluation config</summary>",
        "",
        "```yaml",
        str(prov.get("config", "")).strip(),
        "```",
        "",
        "</details>",
    ]
    return "\n".join(lines)


def validation_section(sec: Mapping[str, Any], parts: list[str]) -> str:
    """Best validation errors of single runs, from their train_summary.json (for variants
    compared on validation only; the test split is not read for them). Runs of the
    horizon-balanced objective show speed RMSE at several horizons and their own score
    (1 per quantity = constant acceleration); older runs speed² + gap_weight gap² at h = 50."""
    rows = []
    horizons = [f"h{h}" for h in sec.get("horizons", [50])]
    for label, run in sec["validation_runs"].items():
        path = RUNS / run / "train_summary.json"
        if not path.exists():
            rows.append([label, f"`{run}`", "not run yet", *[""] * (len(horizons) + 2)])
            continue
        s = json.loads(path.read_text())
        best = s["history"][s["best_epoch"]]
        # summaries before per-horizon records hold the training horizon (50) alone
        by_h = best.get("val_rmse_by_horizon", {}).get("speed") or {"h50": best["val_speed_rmse"]}
        speeds = [f"{by_h[h]:.3f}" if h in by_h else "-" for h in horizons]
        if "val_score" in best:
            score = f"{best['val_score']:.3f}"
        else:
            v, g = best["val_speed_rmse"], best["val_gap_rmse"]
            score = f"{v**2 + sec.get('gap_weight', 0.1) * g**2:.4f}"
        rows.append(
            [
                label,
                f"`{run}`",
                *speeds,
                f"{best['val_gap_rmse']:.3f}",
                score,
                f"{s['epochs_run']} ({s['wall_time_s']:.0f} s)",
            ]
        )
    header = [
        "variant",
        "run",
        *[f"val speed RMSE {h.replace('h', 'h=')}" for h in horizons],
        "val gap RMSE (training horizon)",
        "val score",
        "epochs (time)",
    ]
    parts += [sec.get("about", ""), "", markdown_table(header, rows), ""]
    return "\n".join(parts)


def nested_headings(text: str, top: int = 4) -> str:
    """``text`` with its Markdown headings moved down so the highest becomes level
    ``top``, below the section's own heading (lines inside code fences are left alone)."""
    lines, fenced, levels = text.splitlines(), False, []
    for line in lines:
        fenced ^= line.startswith("```")
        heading = re.match(r"(#+) ", line)
        if heading and not fenced:
            levels.append(len(heading.group(1)))
    shift = max(0, top - min(levels)) if levels else 0
    out, fenced = [], False
    for line in lines:
        fenced ^= line.startswith("```")
        out.append("#" * shift + line if re.match(r"#+ ", line) and not fenced else line)
    return "\n".join(out)


def tables_only(text: str) -> str:
    """A command's Markdown without its provenance: no ``<details>`` blocks, no headings of
    CSV-only tables, and no bullet lines except its ``- verdict`` (the log keeps all of it)."""
    text = re.sub(r"<details>.*?</details>\n?", "", text, flags=re.S)
    text = re.sub(r"^#+ [^\n]*\n\nCSV only: [^\n]*\n?", "", text, flags=re.M)
    kept = [
        line
        for line in text.splitlines()
        if not re.match(r"\s*- ", line) or line.startswith("- verdict")
    ]
    return re.sub(r"\n{3,}", "\n\n", "\n".join(kept))


def included_section(sec: Mapping[str, Any], parts: list[str], full: bool = True) -> str:
    """Markdown written by benchmark commands (their tables, command, revision), as is,
    one file or a list; ``figures`` are copied next to RESULTS.md and shown. ``full=False``
    (RESULTS.md): their tables and verdicts only (:func:`tables_only`)."""
    files = sec["include"] if isinstance(sec["include"], list) else [sec["include"]]
    if not full and isinstance(sec.get("reader_include"), list):  # RESULTS.md shows these
        files = [files[i] for i in sec["reader_include"]]
    paths = [ROOT / f for f in files]
    if not all(p.exists() for p in paths):
        parts += ["Not run yet. Command:", "", f"    {sec['command']}", ""]
        return "\n".join(parts)
    if sec.get("about"):
        parts += [sec["about"], ""]
    for path in paths:
        text = nested_headings(path.read_text() if full else tables_only(path.read_text()))
        parts += [text.strip(), ""]
    figures = [ROOT / fig for fig in sec.get("figures", [])]
    names = [fig.name for fig in figures]
    for fig in figures:
        # figures of the same name (causal_graph.png of two runs) keep their folder's name
        label = fig.name if names.count(fig.name) == 1 else f"{fig.parent.name}_{fig.name}"
        parts += shown_figure(sec["id"], fig, label)
    return "\n".join(parts)


def shown_figure(section_id: str, path: Path, label: str | None = None) -> list[str]:
    """A copy of ``path`` in the repo (so RESULTS.md shows it; the original stays where
    the command wrote it), named ``<section_id>_<label>`` (label: the file name), and its
    Markdown image line; nothing when it does not exist."""
    if not path.exists():
        return []
    FIGURES.mkdir(exist_ok=True)
    copy = FIGURES / f"{section_id}_{label or path.name}"
    shutil.copyfile(path, copy)
    # the link is relative to RESULTS.md, beside which FIGURES is
    return [f"![{section_id} {label or path.name}]({FIGURES.name}/{copy.name})", ""]


def section(sec: Mapping[str, Any], full: bool = True) -> str:
    """One section in full (the experiment log) or, ``full=False``, as RESULTS.md shows it:
    its tables, figures and statements, without training times and provenance, with a link
    to its full record."""
    parts = [f"## {sec['title']}", ""]
    if sec.get("about") and not {"validation_runs", "include"} & set(sec):  # these place it
        parts += [sec["about"], ""]
    if "include" in sec:
        files = sec["include"] if isinstance(sec["include"], list) else [sec["include"]]
        present = all((ROOT / f).exists() for f in files)
        if present and not full and not sec.get("reader_include", False):
            return "\n".join([*parts, log_link(sec), ""])
        return included_section(sec, parts, full) + ("" if full else f"\n{log_link(sec)}\n")
    if "validation_runs" in sec:
        return validation_section(sec, parts)
    if "combine" in sec:
        return combined_section(sec, parts, full)
    eval_dir = RUNS / sec["eval_dir"]
    if not (eval_dir / "provenance.json").exists():
        parts += ["Not run yet. Command:", "", f"    {sec['evaluate']}", ""]
        return "\n".join(parts)
    if full:
        parts += [f"Command: `{sec['evaluate']}`", ""]
    for metric in sec["tables"] if full else sec.get("reader_tables", sec["tables"]):
        unit = "m/s" if metric.startswith("speed") else "m"
        kind = "MAPE, %" if metric.endswith("mape") else f"RMSE, {unit}"
        heading = sec.get("table_titles", {}).get(metric, f"{metric.split('_')[0]} {kind}")
        parts += [
            f"**{heading}**",
            "",
            metric_table(
                eval_dir,
                metric,
                sec["columns"],
                sec.get("digits", 3),
                sec.get("counts", True),
                branches=full,
            ),
            "",
        ]
    for fig in sec.get("figures", []):
        parts += shown_figure(sec["id"], eval_dir / fig)
    if sec.get("compare"):
        parts += [comparison(eval_dir, sec["compare"], sec.get("digits", 3), brief=not full), ""]
    if sec.get("ablations"):
        parts += [ablation_statement(eval_dir, sec["ablations"], sec.get("digits", 3)), ""]
    if not full:
        return "\n".join([*parts, log_link(sec), ""])
    if sec.get("training_times"):
        parts += [
            "**Training time per model** (this machine, 1 torch thread)",
            "",
            training_times(eval_dir),
            "",
        ]
    parts += ["Provenance:", "", provenance_block(eval_dir), ""]
    return "\n".join(parts)


def combined_section(sec: Mapping[str, Any], parts: list[str], full: bool = True) -> str:
    """The evaluation folders of ``sec['combine']`` side by side, one column group per
    label; ``full=False`` (RESULTS.md) without the commands, training times and
    provenance, and with the brief statements."""
    if sec.get("train") and full:
        parts += [f"Fine-tuning: `{sec['train']}`", ""]
    present = {}
    for label, src in sec["combine"].items():
        eval_dir = RUNS / src["eval_dir"]
        if (eval_dir / "provenance.json").exists():
            present[label] = eval_dir
            if full:
                parts.append(f"- {label}: `{src['evaluate']}`")
        else:
            parts.append(f"- {label}: not run yet (`{src['evaluate']}`)")
    if parts[-1] != "":
        parts.append("")
    if not present:
        return "\n".join(parts)
    for metric in sec["tables"] if full else sec.get("reader_tables", sec["tables"]):
        unit = "m/s" if metric.startswith("speed") else "m"
        frames = {label: read_table(d, metric) for label, d in present.items()}
        models = ordered(dict.fromkeys(m for mean, _ in frames.values() for m in mean.index))
        models = [m for m in models if full or not is_branch_row(m)]
        header = ["model"] + [f"{label} {c}" for label in frames for c in sec["columns"]]
        rows = []
        for model in models:
            cells = []
            for mean, std in frames.values():
                for c in sec["columns"]:
                    if model not in mean.index:
                        cells.append("-")
                        continue
                    s = None if std is None else std.loc[model].get(c, float("nan"))
                    cells.append(cell(mean.loc[model, c], s, sec.get("digits", 3)))
            rows.append([model, *cells])
        parts += [f"**{metric.split('_')[0]} RMSE, {unit}**", "", markdown_table(header, rows), ""]
    for label, eval_dir in present.items():
        if sec.get("compare"):
            said = comparison(eval_dir, sec["compare"], sec.get("digits", 3), brief=not full)
            parts += [f"*{label}.* {said}", ""]
        if sec.get("ablations"):
            said = ablation_statement(eval_dir, sec["ablations"], sec.get("digits", 3))
            parts += [f"*{label}.* {said}", ""]
    if not full:
        return "\n".join([*parts, log_link(sec), ""])
    if sec.get("training_times"):  # the same runs under every label: read the first
        parts += [
            "**Training time per model** (this machine, 1 torch thread)",
            "",
            training_times(next(iter(present.values()))),
            "",
        ]
    for label, eval_dir in present.items():
        parts += [f"Provenance ({label}):", "", provenance_block(eval_dir), ""]
    return "\n".join(parts)


def eval_dirs(sec: Mapping[str, Any]) -> list[str]:
    """The evaluation folders a section reads (``eval_dir`` or those of ``combine``)."""
    if "eval_dir" in sec:
        return [sec["eval_dir"]]
    return [src["eval_dir"] for src in sec.get("combine", {}).values()]


def _copy(source: Path, target: Path) -> bool:
    if not source.is_file():
        return False
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(source, target)
    return True


def _relative_path(value: str, source_root: Path, run: Path) -> str:
    """``value`` relative to ``source_root`` when it is under it; an absolute path into the
    run's own folder written by another checkout of the repository (``.../<run>/...``)
    from the run folder on; any other absolute file path (a run trained elsewhere and
    copied here) as ``<run>/<file name>``, the file the run folder holds; anything else
    unchanged."""
    prefix = str(source_root.resolve()) + "/"
    if value.startswith(prefix):
        return value[len(prefix) :]
    marker = "/" + run.as_posix().strip("/") + "/"
    if value.startswith("/") and marker in value:
        return value[value.index(marker) + 1 :]
    if value.startswith("/") and Path(value).suffix:
        return f"{run.as_posix().strip('/')}/{Path(value).name}"
    return value


def _copy_summary(source: Path, target: Path, source_root: Path, run: Path) -> bool:
    """A run's train_summary.json, its file paths made relative (the copies name no folder
    of the machine that trained the run), see :func:`_relative_path`."""
    if not source.is_file():
        return False
    summary = json.loads(source.read_text())
    for key, value in summary.items():
        if isinstance(value, str):
            summary[key] = _relative_path(value, source_root, run)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(json.dumps(summary, indent=1) + "\n")
    return True


def collect(cfg: Mapping[str, Any], source_root: Path = ROOT, runs: Path | None = None) -> int:
    """Copy what every section reads from ``source_root`` (where the commands wrote it)
    to ``runs`` (default :data:`RUNS`): per evaluation folder its ``provenance.json``,
    ``runs.csv``, the CSV tables and figures the section shows, and every listed run's
    ``train_summary.json``; per validation run its ``train_summary.json``; a section's
    ``include_source`` (Markdown a command wrote, or a list) to its ``include`` (the same
    length). Folders that
    are not on disk keep their earlier copies. Returns the number of files copied."""
    runs = RUNS if runs is None else runs
    copied = 0
    for sec in cfg["sections"]:
        names = [*sec.get("tables", [])]
        if sec.get("compare"):
            names.append(sec["compare"]["metric"])
        for folder in eval_dirs(sec):
            wanted = ["provenance.json", "runs.csv", *(f"{n}.csv" for n in names)]
            wanted += sec.get("figures", [])
            for name in wanted:
                copied += _copy(source_root / folder / name, runs / folder / name)
            listed = source_root / folder / "runs.csv"
            if listed.is_file():
                for run in pd.read_csv(listed)["run"]:
                    name = Path(run) / "train_summary.json"
                    copied += _copy_summary(source_root / name, runs / name, source_root, Path(run))
        if sec.get("include_source"):  # a command's own Markdown, copied as the include
            sources, includes = (
                v if isinstance(v, list) else [v] for v in (sec["include_source"], sec["include"])
            )
            for source, include in zip(sources, includes, strict=True):
                copied += _copy(source_root / source, ROOT / include)
        for run in sec.get("validation_runs", {}).values():
            name = Path(run) / "train_summary.json"
            copied += _copy_summary(source_root / name, runs / name, source_root, Path(run))
    return copied


def log_link(sec: Mapping[str, Any]) -> str:
    """The line of a RESULTS.md section that points to its full record in the log."""
    return (
        "Commands, provenance, training times and the evaluation config: "
        f"[experiment log]({LOG.as_posix()}#{sec['id']})."
    )


def log_section(sec: Mapping[str, Any]) -> str:
    """A section of the experiment log: an anchor, the heading, its status, the rest."""
    heading, rest = section(sec).split("\n", 1)
    return f'<a id="{sec["id"]}"></a>\n\n{heading}\n\n*Status: {STATUS[sec["status"]]}.*\n{rest}'


def check_statuses(cfg: Mapping[str, Any]) -> None:
    """Every section says whether it is final, a validation choice or superseded."""
    wrong = [s.get("id", "?") for s in cfg["sections"] if s.get("status") not in STATUS]
    if wrong:
        raise SystemExit(
            f"results config: sections {wrong} need status: one of {', '.join(STATUS)}"
        )


def revisions(cfg: Mapping[str, Any]) -> str:
    """The git revisions and data fingerprints of the headline's evaluations."""
    seen: dict[tuple[str, str], list[str]] = {}
    for entry in cfg["headline"]["sets"]:
        path = RUNS / entry["eval_dir"] / "provenance.json"
        if path.exists():
            prov = json.loads(path.read_text())
            key = (prov.get("git_revision", "?"), prov.get("data_fingerprint", "?"))
            seen.setdefault(key, []).append(entry["label"])
    return "; ".join(
        f"`{rev}` (data `{fp}`): {', '.join(labels)}" for (rev, fp), labels in seen.items()
    )


def reader(cfg: Mapping[str, Any]) -> str:
    """RESULTS.md: the headline, the final sections, the index of the others."""
    parts = [
        f"# {cfg['title']}",
        "",
        "Generated by `python scripts/make_results.py` from the evaluation folders named in "
        "`cpidlm/configs/results.yaml` (their tables committed under `results/runs/`); do "
        f"not edit by hand. Every section in full, with its commands, provenance and "
        f"config: [`{LOG.as_posix()}`]({LOG.as_posix()}).",
        "",
        *[f"- {line}" for line in cfg.get("summary_lines", [])],
    ]
    if cfg.get("headline"):
        parts += [
            f"- Revisions of the headline's evaluations: {revisions(cfg)}.",
            "",
            "## Headline",
            "",
            cfg["headline"]["about"],
            "",
            headline(RUNS, cfg["headline"]),
            "",
            *cfg["headline"].get("notes", []),
        ]
    parts.append("")
    finals = [s for s in cfg["sections"] if s["status"] == "final"]
    parts += [section(sec, full=False) for sec in finals]
    others = [
        s for st in ("validation", "superseded") for s in cfg["sections"] if s["status"] == st
    ]
    if others:
        parts += ["## Validation choices and superseded configurations", ""]
    for sec in others:
        link = f"{LOG.as_posix()}#{sec['id']}"
        parts.append(f"- {STATUS[sec['status']]}: [{sec['title']}]({link})")
    return "\n".join(parts).rstrip() + "\n"


def experiment_log(cfg: Mapping[str, Any]) -> str:
    """docs/experiment_log.md: every section in full (figure links made relative to docs/)."""
    parts = [
        f"# {cfg['title']}: the experiment log",
        "",
        "Generated by `python scripts/make_results.py` with RESULTS.md, from the same "
        "evaluation folders; do not edit by hand. Every section in full, in the order of "
        "`cpidlm/configs/results.yaml`, each with its status: final (what RESULTS.md "
        "shows), validation choice (read the validation platoons only) or superseded (an "
        "earlier configuration, kept as the record of how the current one was reached).",
        "",
        cfg["intro"],
        "",
        "Training commands:",
        "",
        *[f"    {c}" for c in cfg.get("train_commands", [])],
        "",
    ]
    parts += [log_section(sec) for sec in cfg["sections"]]
    text = "\n".join(parts).rstrip() + "\n"
    return text.replace(f"]({FIGURES.name}/", f"](../{FIGURES.name}/")


def main(argv: Sequence[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(ROOT / "cpidlm" / "configs" / "results.yaml"))
    parser.add_argument("--out", default=str(ROOT / "RESULTS.md"))
    parser.add_argument(
        "--log", default=None, help="the experiment log (default: docs/experiment_log.md)"
    )
    parser.add_argument(
        "--collect",
        action="store_true",
        help="first copy the files RESULTS.md reads from the run folders to results/runs/",
    )
    args = parser.parse_args(argv)
    cfg = yaml.safe_load(Path(args.config).read_text())
    check_statuses(cfg)
    if args.collect:
        print(f"copied {collect(cfg)} files to {RUNS.relative_to(ROOT)}")
    ORDER[:] = cfg.get("model_order", [])
    out = Path(args.out)
    log_path = Path(args.log) if args.log else out.parent / LOG
    log_path.parent.mkdir(parents=True, exist_ok=True)
    log_path.write_text(experiment_log(cfg))
    out.write_text(reader(cfg))
    print(f"wrote {out} and {log_path}")
    return out


if __name__ == "__main__":
    main()
