"""Tables as Markdown and CSV, each carrying the provenance docs/protocol.md asks for.

A :class:`Table` holds the mean over runs and, when several runs (training seeds) share a
model name, the sample standard deviation (ddof = 1) beside it. Markdown shows
``mean ± std``; the CSV has the mean columns and, when any std exists, one ``<column> std``
column per mean column. Every output folder also gets ``provenance.json`` (command, git
revision, data fingerprint, config), which covers each CSV in it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from cpidlm.evaluation.metrics import HORIZONS, MAPE_FLOOR, ErrorAccumulator

PACKAGE_DIR = Path(__file__).resolve().parent.parent
Runs = ErrorAccumulator | Sequence[ErrorAccumulator]


def git_revision(cwd: str | Path | None = None) -> str:
    """The current git commit (with ``-dirty`` when the tree has changes), or ``unknown``.

    ``cwd`` defaults to the package's folder, so the revision is the code's, wherever the
    command runs from."""

    def git(*args: str) -> str:
        out = subprocess.run(
            ["git", *args], cwd=cwd or PACKAGE_DIR, capture_output=True, text=True, check=True
        )
        return out.stdout.strip()

    try:
        rev = git("rev-parse", "--short=12", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
        return rev + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


@dataclass
class Table:
    """A table of means over runs, with the standard deviation over runs where defined.

    Attributes:
        mean: the values.
        std: same shape as ``mean``; NaN where a cell comes from one run (None: no std).
        markdown: include it in ``tables.md`` (long tables such as per-step curves are
            CSV only).
    """

    mean: pd.DataFrame
    std: pd.DataFrame | None = None
    markdown: bool = True

    @property
    def has_std(self) -> bool:
        return self.std is not None and bool(np.isfinite(self.std.to_numpy(dtype=float)).any())

    def to_csv_frame(self) -> pd.DataFrame:
        """Mean columns, then ``<column> std`` columns when any std exists."""
        if not self.has_std:
            return self.mean
        std = self.std.reindex_like(self.mean)
        std.columns = [f"{c} std" for c in self.mean.columns]
        return pd.concat([self.mean, std], axis=1)


def _as_runs(value: Runs) -> list[ErrorAccumulator]:
    return [value] if isinstance(value, ErrorAccumulator) else list(value)


def aggregate(per_model: Mapping[Any, Sequence[Mapping[Any, float]]]) -> Table:
    """Mean and sample std over runs: rows = keys of ``per_model``, columns = the keys of the
    per-run mappings (union, in first-seen order)."""
    means, stds = {}, {}
    for key, runs in per_model.items():
        frame = pd.DataFrame([dict(r) for r in runs], dtype=float)
        means[key] = frame.mean(axis=0)
        stds[key] = frame.std(axis=0, ddof=1) if len(frame) > 1 else frame.iloc[0] * np.nan
    mean = pd.DataFrame.from_dict(means, orient="index")
    std = pd.DataFrame.from_dict(stds, orient="index").reindex_like(mean)
    if isinstance(mean.index[0], tuple):
        mean.index = pd.MultiIndex.from_tuples(mean.index)
        std.index = mean.index
    return Table(mean=mean, std=std)


def horizon_table(
    results: Mapping[str, Runs], metric: str, horizons: Sequence[int] = HORIZONS
) -> Table:
    """Rows: models; columns: ``h=<h>``; values: ``metric`` (e.g. ``speed_rmse``), mean (and
    std) over the runs of each model."""
    per_model = {
        name: [
            {f"h={h}": v for h, v in acc.summary(horizons)[metric].items()}
            for acc in _as_runs(runs)
        ]
        for name, runs in results.items()
    }
    table = aggregate(per_model)
    table.mean.index.name = table.std.index.name = "model"
    return table


def position_table(results: Mapping[str, Runs], metric: str, horizon: int) -> Table:
    """Rows: follower positions (1 = first follower); columns: models; ``metric`` at
    ``horizon`` for each position alone."""
    per_model = {
        name: [
            {p: acc.summary([horizon], position=p)[metric][horizon] for p in acc.positions}
            for acc in _as_runs(runs)
        ]
        for name, runs in results.items()
    }
    table = aggregate(per_model)
    mean, std = table.mean.T, table.std.T
    mean.index.name = std.index.name = "position"
    return Table(mean=mean, std=std)


def per_step_table(results: Mapping[str, Runs]) -> Table:
    """Rows: (model, step 1..F); columns: ``speed_rmse``, ``gap_rmse`` at that step alone
    (the per-step error curve). CSV only."""
    per_key: dict[tuple[str, int], list[dict[str, float]]] = {}
    for name, runs in results.items():
        for acc in _as_runs(runs):
            speed, gap = acc.curve("speed"), acc.curve("gap")
            for step in range(acc.future):
                per_key.setdefault((name, step + 1), []).append(
                    {"speed_rmse": float(speed[step]), "gap_rmse": float(gap[step])}
                )
    table = aggregate(per_key)
    table.mean.index.names = table.std.index.names = ["model", "step"]
    table.markdown = False
    return table


def grouped_table(
    groups: Mapping[str, Mapping[str, Runs]],
    metric: str,
    horizons: Sequence[int],
    level: str,
) -> Table:
    """Rows: (group label, model); columns: ``n`` (follower-windows in the group) and
    ``h=<h>``. Empty groups are left out."""
    per_key: dict[tuple[str, str], list[dict[str, float]]] = {}
    for label, results in groups.items():
        for name, runs in results.items():
            for acc in _as_runs(runs):
                if acc.n_windows_followers == 0:
                    continue
                row = {"n": float(acc.n_windows_followers)}
                row.update({f"h={h}": v for h, v in acc.summary(horizons)[metric].items()})
                per_key.setdefault((label, name), []).append(row)
    table = aggregate(per_key)
    table.mean.index.names = table.std.index.names = [level, "model"]
    table.mean["n"] = table.mean["n"].astype(int)
    table.std["n"] = np.nan  # a count, the same for every run
    return table


def _cell(value: Any, std: Any, digits: int) -> str:
    if isinstance(value, (float, np.floating)) and not isinstance(value, bool):
        if not np.isfinite(value):
            return "-"
        text = f"{value:.{digits}f}"
        if std is not None and isinstance(std, (float, np.floating)) and np.isfinite(std):
            text += f" ± {std:.{digits}f}"
        return text
    return str(value)


def to_markdown(table: pd.DataFrame | Table, digits: int = 3) -> str:
    """A GitHub Markdown table (no extra dependency); ``mean ± std`` cells for a
    :class:`Table` with std; one leading column per index level."""
    tab = table if isinstance(table, Table) else Table(mean=table)
    df, std = tab.mean, tab.std.reindex_like(tab.mean) if tab.std is not None else None
    names = [n or "" for n in df.index.names]
    header = "| " + " | ".join(names + [str(c) for c in df.columns]) + " |"
    rule = "|" + "---|" * (len(df.columns) + len(names))
    lines = [header, rule]
    for i, idx in enumerate(df.index):
        keys = list(idx) if isinstance(idx, tuple) else [idx]
        # cell by cell, so an integer column stays an integer (iterrows upcasts rows)
        cells = [
            _cell(df.iat[i, j], std.iat[i, j] if std is not None else None, digits)
            for j in range(len(df.columns))
        ]
        lines.append("| " + " | ".join([*(str(k) for k in keys), *cells]) + " |")
    return "\n".join(lines)


def provenance_record(
    config_text: str, data_fingerprint: str, extra: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """Command, git revision, data fingerprint, MAPE floor, config and ``extra``, as a dict."""
    return {
        "command": " ".join(sys.argv),
        "git_revision": git_revision(),
        "data_fingerprint": data_fingerprint,
        "mape_floor": {"speed_m_per_s": MAPE_FLOOR["speed"], "gap_m": MAPE_FLOOR["gap"]},
        **dict(extra or {}),
        "config": config_text,
    }


def provenance(
    config_text: str, data_fingerprint: str, extra: Mapping[str, Any] | None = None
) -> str:
    """The provenance block of ``tables.md`` (see :func:`provenance_record`)."""
    return provenance_markdown(provenance_record(config_text, data_fingerprint, extra))


def provenance_markdown(record: Mapping[str, Any]) -> str:
    lines = [
        f"- command: `{record['command']}`",
        f"- git revision: `{record['git_revision']}`",
        f"- data fingerprint: `{record['data_fingerprint']}`",
        f"- MAPE floor: {MAPE_FLOOR['speed']} m/s for speed, {MAPE_FLOOR['gap']} m for gap",
    ]
    skip = {"command", "git_revision", "data_fingerprint", "mape_floor", "config"}
    for key, value in record.items():
        if key in skip:
            continue
        if isinstance(value, (list, tuple)):
            lines.append(f"- {key}:")
            lines += [f"  - {v}" for v in value]
        else:
            lines.append(f"- {key}: {value}")
    lines += [
        "",
        "<details><summary>config</summary>",
        "",
        "```yaml",
        str(record["config"]).strip(),
        "```",
        "",
        "</details>",
    ]
    return "\n".join(lines)


def write_tables(
    out_dir: Path,
    title: str,
    tables: Mapping[str, pd.DataFrame | Table],
    provenance_text: str,
    record: Mapping[str, Any] | None = None,
    notes: Mapping[str, str] | None = None,
) -> Path:
    """Write each table as CSV and all (but CSV-only ones) in one Markdown file with the
    provenance; ``record`` also goes to ``provenance.json``; ``notes`` are one line under a
    table's heading (e.g. its unit and horizon)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    parts = [f"# {title}", "", provenance_text, ""]
    for name, table in tables.items():
        tab = table if isinstance(table, Table) else Table(mean=table)
        tab.to_csv_frame().to_csv(out_dir / f"{name}.csv")
        if not tab.markdown:
            parts += [f"## {name}", "", f"CSV only: `{name}.csv`", ""]
            continue
        parts += [f"## {name}", ""]
        if notes and name in notes:
            parts += [notes[name], ""]
        parts += [to_markdown(tab), ""]
    if record is not None:
        (out_dir / "provenance.json").write_text(json.dumps(dict(record), indent=1, default=str))
    md = out_dir / "tables.md"
    md.write_text("\n".join(parts))
    return md
