"""The data doctor, every problem of a data set at once with the override that repairs it::

    python -m cpidlm.data.check target=<file or folder> [data.<key>=<value> ...] [fix=OUT]
    python -m cpidlm.data.check data=<data config name> [data.<key>=<value> ...]

Reads the data in any supported layout (interchange, wide platoon CSVs, pair manifests,
NGSIM official files and pair tables, or a data config of ``cpidlm/configs/data/``) and prints
every problem at once: units, ids, time order, time steps and gaps, laps, overlapping
vehicles, position jumps, copied trajectories, speed against position, accelerations,
each with its count, where it is first, and the override that repairs it
(:mod:`cpidlm.data.doctor`). It then prints the overrides that make the data load,
checked by loading it with them, for ``train.py``, ``evaluate.py`` or this command.
Config ``cpidlm/configs/check.yaml``; every ``data=`` and ``data.<key>=<value>`` argument is
a reader override the data is read with, passed to the doctor as given.

``fix=OUT`` writes the repaired data (interchange format, ``.csv`` or ``.parquet``)
and ``OUT`` + ``.repairs.txt``: the overrides used and every line of the load report
(what was cut, trimmed, moved, resampled, smoothed, dropped).

Exit status: 0 when the data loads as given, 1 when problems were found, 2 for an error
of the command (a path that does not exist, a bad override).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

from cpidlm.data.doctor import Diagnosis, diagnose
from cpidlm.data.errors import DataError
from cpidlm.data.findings import Finding
from cpidlm.data.interchange import write_interchange
from cpidlm.entrypoints import exit_with_error, hydra_command


def _repair_text(f: Finding, diag: Diagnosis) -> str:
    """What repairs ``f``: its overrides among the suggestions, else why none."""
    for repair in f.repairs:
        keys = {item.partition("=")[0] for item in repair}
        used = [f"{k}={diag.overrides[k]}" for k in keys if k in diag.overrides]
        if used:
            return "repair: " + " ".join(sorted(used))
    if diag.loads:
        return "gone once the other repairs are applied"
    options = " | ".join(" ".join(r) for r in f.repairs)
    return f"repair by hand: {options}" if options else "repair by hand: as the message says"


def summary_lines(diag: Diagnosis) -> list[str]:
    """The doctor's report as lines of text."""
    out = [f"{diag.target}: read as {diag.layout}"]
    if diag.noise is not None:
        out.append(f"position noise about {diag.noise:.3f} m (third differences of x)")
    out.append(f"{len(diag.findings)} problems" + (":" if diag.findings else ""))
    for f in diag.findings:
        out.append(f"  [{f.rule}] x{f.count} {f.where}: {f.message}")
        out.append(f"      {_repair_text(f, diag)}")
    suggested = " ".join(f"{k}={v}" for k, v in diag.overrides.items())
    if diag.loads:
        n = len(diag.platoons)
        vehicles = len({v for p in diag.platoons for v in p.vehicle_ids})
        out.append(
            f"loads into {n} platoons, {vehicles} vehicles"
            + (f" with: {suggested}" if suggested else " as given")
        )
    else:
        out.append(f"still refused{' with: ' + suggested if suggested else ''}: {diag.remaining}")
    if diag.notes:
        out.append("what the readers report:")
        out += [f"  {line}" for line in diag.notes]
    return out


def write_fix(diag: Diagnosis, out: Path, overrides: list[str]) -> Path:
    """Write the repaired platoons to ``out`` and the repair report beside it.

    Raises:
        DataError: the data does not load even with the suggested overrides.
    """
    if not diag.loads:
        raise DataError(diag.target, f"fix: no repair makes it load: {diag.remaining}")
    write_interchange(diag.platoons, out)
    used = [*overrides, *(f"{k}={v}" for k, v in diag.overrides.items())]
    lines = [f"repaired from {diag.target} with: {' '.join(used) or '(no overrides)'}"]
    lines += diag.notes
    report = out.with_name(out.name + ".repairs.txt")
    report.write_text("\n".join(lines) + "\n")
    return report


def reader_overrides(args: Sequence[str]) -> tuple[list[str], list[str]]:
    """``args`` split into the doctor's reader overrides (``data=<name>``,
    ``data.<key>=<value>``) and the command's own (``target=``, ``fix=``, Hydra flags)."""
    ours = [a for a in args if a.startswith(("data=", "data."))]
    return ours, [a for a in args if a not in ours]


def check_data(target: str | None, fix: str | None, overrides: list[str]) -> int:
    """Run the doctor on ``target`` (or the ``data=<name>`` among ``overrides``), print its
    report, write the repaired data to ``fix``; returns the exit status of the module
    docstring (0 loads as given, 1 problems found)."""
    named = [o for o in overrides if o.startswith("data=")]
    if target is None and not named:
        raise DataError("target", "give the data to check: target=<file or folder>, or data=<name>")
    if target is not None and named:
        raise DataError("target", f"give target=<path> or {named[0]}, not both")
    if fix is not None and Path(fix).suffix not in (".csv", ".parquet"):
        raise DataError("fix", f"{fix}: the interchange format is written as .csv or .parquet")
    target = target if target is not None else named[0]
    overrides = [o for o in overrides if o not in named]
    diag = diagnose(target, overrides)
    print("\n".join(summary_lines(diag)))
    if fix is not None:
        report = write_fix(diag, Path(fix), overrides)
        print(f"wrote {fix} and {report}")
    return 0 if not diag.findings else 1


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m cpidlm.data.check target=<path> ...``: the exit status of the module
    docstring."""
    args = sys.argv[1:] if argv is None else list(argv)
    overrides, own = reader_overrides(args)
    if "--fix" in own:  # the command line of an earlier version
        exit_with_error("--fix: write the repaired data with fix=<OUT.csv or OUT.parquet>")
    bare = [a for a in own if "=" not in a and not a.startswith("-")]
    if bare:  # the same: the path alone
        exit_with_error(f"{bare[0]}: name the data to check as target={bare[0]}")
    status = {}

    def task(cfg) -> None:
        target = None if cfg.target is None else str(cfg.target)
        fix = None if cfg.fix is None else str(cfg.fix)
        status["code"] = check_data(target, fix, overrides)

    hydra_command("check", task, own)
    return status.get("code", 0)


if __name__ == "__main__":
    sys.exit(main())
