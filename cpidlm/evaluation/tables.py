"""Tables as Markdown and CSV, each carrying the provenance PROTOCOL.md asks for."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import pandas as pd

from cpidlm.evaluation.metrics import HORIZONS, MAPE_FLOOR, ErrorAccumulator


def git_revision(cwd: str | Path | None = None) -> str:
    """The current git commit (with ``-dirty`` when the tree has changes), or ``unknown``."""

    def git(*args: str) -> str:
        out = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, check=True)
        return out.stdout.strip()

    try:
        rev = git("rev-parse", "--short=12", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
        return rev + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def horizon_table(
    results: Mapping[str, ErrorAccumulator], metric: str, horizons: Sequence[int] = HORIZONS
) -> pd.DataFrame:
    """Rows: models; columns: horizons; values: ``metric`` (e.g. ``speed_rmse``)."""
    rows = {}
    for name, acc in results.items():
        rows[name] = acc.summary(horizons)[metric]
    df = pd.DataFrame.from_dict(rows, orient="index")
    df.columns = [f"h={h}" for h in df.columns]
    return df


def position_table(acc: ErrorAccumulator, metric: str, horizon: int) -> pd.DataFrame:
    """Rows: follower positions; one column: ``metric`` at ``horizon``."""
    return pd.DataFrame(
        {
            f"{metric} h={horizon}": {
                p: acc.summary([horizon], position=p)[metric][horizon] for p in acc.positions
            }
        }
    )


def to_markdown(df: pd.DataFrame, digits: int = 3) -> str:
    """A GitHub Markdown table (no extra dependency)."""
    header = "| " + " | ".join([df.index.name or ""] + [str(c) for c in df.columns]) + " |"
    rule = "|" + "---|" * (len(df.columns) + 1)
    lines = [header, rule]
    for idx, row in df.iterrows():
        cells = [f"{v:.{digits}f}" if isinstance(v, float) else str(v) for v in row]
        lines.append("| " + " | ".join([str(idx), *cells]) + " |")
    return "\n".join(lines)


def provenance(
    config_text: str, data_fingerprint: str, extra: Mapping[str, str] | None = None
) -> str:
    lines = [
        f"- command: `{' '.join(sys.argv)}`",
        f"- git revision: `{git_revision()}`",
        f"- data fingerprint: `{data_fingerprint}`",
        f"- MAPE floor: {MAPE_FLOOR['speed']} m/s for speed, {MAPE_FLOOR['gap']} m for gap",
    ]
    lines += [f"- {k}: {v}" for k, v in (extra or {}).items()]
    lines += [
        "",
        "<details><summary>config</summary>",
        "",
        "```yaml",
        config_text.strip(),
        "```",
        "",
        "</details>",
    ]
    return "\n".join(lines)


def write_tables(
    out_dir: Path, title: str, tables: Mapping[str, pd.DataFrame], provenance_text: str
) -> Path:
    """Write each table as CSV and all of them in one Markdown file with provenance."""
    out_dir.mkdir(parents=True, exist_ok=True)
    parts = [f"# {title}", "", provenance_text, ""]
    for name, df in tables.items():
        df.to_csv(out_dir / f"{name}.csv")
        parts += [f"## {name}", "", to_markdown(df), ""]
    md = out_dir / "tables.md"
    md.write_text("\n".join(parts))
    return md
