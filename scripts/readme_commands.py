"""Run every command of README.md in the README's order, each on a tiny budget.

    python scripts/readme_commands.py [--mirror <data root copy or URL>] [--list]
                                      [--from N] [--to N] [--log <file>]

Run it from the root of a checkout. Each command of README.md's code blocks is looked up
in ``PLAN`` below: either it is run, with its placeholders (``<run folder>``, ...) filled
with the runs written by earlier commands and the tiny-budget overrides of README.md's
"Every command in a few minutes" appended (a later override wins, so ``train.epochs=20
train.epochs=1`` trains one epoch), or it is skipped with the reason given. A README
command that the plan does not know, or a plan entry the README no longer has, is an
error: the two change together. Prints each command as run, its exit status and its wall
time; exits 1 when any command failed.

``--mirror``: where the curated data sets come from on a machine without internet (the
``mirror=`` of ``python -m cpidlm.data.fetch``); it is added to the fetch commands.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

# the tiny budgets (README.md, "Every command in a few minutes")
TRAIN = "train.epochs=1 train.max_train_windows=256 train.max_val_windows=128"
SAM = (
    "++model.net.physics.sam.nruns=1 ++model.net.physics.sam.train_steps=200 "
    "++model.net.physics.sam.average_steps=100 ++model.net.physics.sam.n_samples=2000"
)
CALIBRATION = (
    "++model.net.physics.calibration.optimiser.direct_maxfun=60 "
    "++model.net.physics.calibration.optimiser.slsqp_maxiter=5 "
    "++model.net.physics.calibration.data.max_units=20 "
    "++model.net.physics.calibration.data.window=100"
)
EVAL = "eval.stride=50 eval.figures.parameter_stride=50"
LEADER = "leader.epochs=1 leader.max_train_windows=256 leader.max_val_windows=128"
DISCOVER = "causal.nruns=1 causal.train_steps=200 causal.average_steps=100 causal.n_samples=2000"

# a user's own file in the interchange format (README's "your own file")
OWN_FILE = (
    'python -c "from cpidlm.data.synthetic import generate_platoons; '
    "from cpidlm.data.interchange import write_interchange; "
    "write_interchange(generate_platoons(n_platoons=4, n_vehicles=4, duration=30.0, seed=5)"
    ".platoons, 'outputs/own.csv')\""
)


@dataclass
class Run:
    """Run the README command with ``fill`` (placeholder -> value, ``{name}`` a run saved
    by an earlier command) and ``extra`` appended; ``save`` names the run folder the
    command writes (the newest folder under ``saves_from``); ``before``: a command that
    makes what the README command expects a user to have."""

    extra: str = ""
    fill: dict[str, str] = field(default_factory=dict)
    save: str | None = None
    saves_from: str = "outputs/runs"
    before: str | None = None
    mirror: bool = False  # add mirror=<--mirror> (a fetch command)


@dataclass
class Skip:
    reason: str


PLAN: dict[str, Run | Skip] = {
    # Set up
    "pip install -e . && python train.py && python evaluate.py": Run(extra="", save="setup"),
    'pip install -e ".[dev]"': Skip("the full install: the package is already installed"),
    "pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu": Skip(
        "the CPU build from PyTorch's index: needs the internet, torch is installed"
    ),
    "pip install -e .": Skip("the light install alone: the package is already installed"),
    'python -m pytest -n 2 -m "not slow"': Skip("the test suite itself (CI: bash .ci/run)"),
    "python -m pytest -n 2 -m slow": Skip("the test suite itself (CI: bash .ci/run)"),
    # Use
    "python -m cpidlm.data.fetch dataset=curated": Run(mirror=True),
    "python train.py data=ngsim_i80_platoons model=cpidlm train.epochs=20": Run(
        extra=f"{TRAIN} {SAM}", save="cpidlm"
    ),
    "python evaluate.py run=outputs/runs/<run folder> eval.setting=platoon": Run(
        extra=EVAL, fill={"outputs/runs/<run folder>": "{cpidlm}"}
    ),
    "python evaluate.py eval.setting=pair eval.split=test": Run(extra=EVAL),
    "python evaluate.py runs_dir=multirun/<date>_<time> eval.setting=platoon": Skip(
        "needs a multirun folder: the same command runs on multirun/tables below"
    ),
    'python evaluate.py "runs=[outputs/runs/*_ngsim_i80_platoons_*]" '
    "eval.setting=platoon-predicted-leader": Run(extra=EVAL),
    "python evaluate.py run=<run folder> eval.setting=pair-predicted-leader "
    "eval.leader_model=outputs/leaders/<leader run>": Run(
        extra=EVAL,
        fill={"<run folder>": "{cpidlm}", "outputs/leaders/<leader run>": "{leader}"},
    ),
    "python evaluate.py run=<run folder> eval.setting=platoon eval.regime=oscillation": Run(
        extra=EVAL, fill={"<run folder>": "{cpidlm}"}
    ),
    "python evaluate.py run=<run folder> dataset=openacc_human eval.setting=platoon": Run(
        extra=EVAL, fill={"<run folder>": "{cpidlm}"}
    ),
    "python evaluate.py run=<run folder> data=interchange data.loader.path=<file.csv> "
    "data.split.method=all_test": Run(
        extra=EVAL,
        fill={"<run folder>": "{cpidlm}", "<file.csv>": "outputs/own.csv"},
        before=OWN_FILE,
    ),
    "python -m cpidlm.data.fetch dataset=ngsim_i80": Skip(
        "the official NGSIM files: several GB from the U.S. DOT site, not mirrored "
        "(tests/data/fetch/ checks the download code)"
    ),
    "python -m cpidlm.data.summary names=[ngsim_i80_platoons,openacc_astazero]": Run(),
    "python train.py resume=outputs/runs/<run folder>": Run(
        fill={"outputs/runs/<run folder>": "{setup}"}
    ),
    "OMP_NUM_THREADS=1 torchrun --nproc_per_node=2 train.py model=cpidlm": Run(
        extra=f"{TRAIN} {SAM}"
    ),
    "python train.py data=openacc_astazero model=cpidlm train.init_from=<run folder> "
    "data.train_fraction=0.5": Run(extra=TRAIN, fill={"<run folder>": "{cpidlm}"}),
    "python benchmarks/bench_train.py --model cpidlm": Run(extra="--steps 2 --batch 32"),
    # Learned leader model
    "python -m cpidlm.training.leader data=ngsim_i80_platoons": Run(
        extra=LEADER, save="leader", saves_from="outputs/leaders"
    ),
    "python evaluate.py run=<run folder> eval.setting=pair-predicted-leader "
    "eval.leader_model=outputs/leaders/<time>_ngsim_i80_platoons": Run(
        extra=EVAL,
        fill={"<run folder>": "{cpidlm}", "outputs/leaders/<time>_ngsim_i80_platoons": "{leader}"},
    ),
    "python evaluate.py run=<run folder> eval.setting=platoon-predicted-leader "
    "eval.leader_model=<same>": Run(
        extra=EVAL, fill={"<run folder>": "{cpidlm}", "<same>": "{leader}"}
    ),
    # Physics and estimation
    "python -m cpidlm.calibrate split=train out=outputs/calibration/idm.json": Run(
        extra="direct_maxfun=60 slsqp_maxiter=5 max_units=20 window=100"
    ),
    "python -m cpidlm.calibrate data=ngsim_i80_pairs split=all per_driver=true "
    "out=outputs/calibration/idm_per_driver.json": Run(extra="max_units=10"),
    "python -m cpidlm.physics.sensitivity out_dir=outputs/sensitivity": Run(),
    "python benchmarks/ekf_convergence.py --trials 50 --out-dir outputs/ekf": Run(
        extra="--trials 2 --observations 100"
    ),
    # Benchmarks
    "python benchmarks/make_ngsim_like_csv.py --out outputs/ngsim_like.csv": Run(
        extra="--rows 40000 --seconds 60 --vehicles-per-lane 120"
    ),
    "python benchmarks/bench_preprocess.py outputs/ngsim_like.csv": Run(),
    "python benchmarks/bench_physics.py": Run(extra="--repeats 2"),
    "python benchmarks/bench_inference.py --model cpidlm": Run(extra="--repeats 3 --batch 64"),
    "python benchmarks/bench_startup.py": Run(extra="--repeats 1"),
    # Data
    "python -m cpidlm.data.fetch dataset=curated mirror=/path/to/a/copy": Run(
        fill={"/path/to/a/copy": "{mirror}"}
    ),
    "python train.py data=ngsim_i80_platoons": Run(extra=TRAIN, save="lstm"),
    "export CPIDLM_DATA=/elsewhere/data": Skip("a shell setting, not a command"),
    # The paper's tables
    "python train.py -m tune=cpidlm": Run(
        extra=f"hydra.sweeper.n_trials=2 hydra.sweeper.sampler.n_startup_trials=1 "
        f"train.time_budget_s=1 {TRAIN} {SAM}"
    ),
    "python scripts/collect_tuning.py": Skip(
        "rewrites the committed cpidlm/configs/tuned/ and results/tuning/ from the searches of "
        "every model, which the tiny search above does not stand for"
    ),
    # (no calibration overrides: ++model.net.physics.* would give the LSTM a physics part)
    "python train.py -m experiment=tables": Run(extra=f"tuned=lstm,pl_idm seed=0 {TRAIN}"),
    # two causal models: the SAM overrides would give the LSTM a physics part
    "python train.py -m experiment=tables tuned=cpidlm,cpl_idm seed=0": Run(extra=f"{TRAIN} {SAM}"),
    "python train.py experiment=paper model=idm hydra.run.dir=multirun/tables/idm_seed0": Run(
        extra=f"{TRAIN} {CALIBRATION}"
    ),
    "python -m cpidlm.training.leader experiment=paper hydra.run.dir=outputs/leaders/paper": Run(
        extra=LEADER
    ),
    "python evaluate.py runs_dir=multirun/tables eval.setting=platoon": Run(extra=EVAL),
    "python train.py -m experiment=generalization": Run(extra=f"tuned=lstm,pl_idm seed=0 {TRAIN}"),
    # the IDM recalibrated on a fraction's training period (a single run: in the sweep the
    # experiment's tuned list would apply to it)
    "python train.py experiment=generalization model=idm data.train_fraction=0.5 "
    "+model.net.physics.calibration.data.window=600 "
    "hydra.run.dir=multirun/generalization/idm_f0.5_seed0": Run(extra=f"{TRAIN} {CALIBRATION}"),
    # from the committed copies under results/runs/: the same RESULTS.md as in the repository
    "python scripts/make_results.py": Run(),
    "python train.py -m experiment=peer model=cpidlm seed=0 hydra.sweep.dir=multirun/peer": Run(
        extra=f"{TRAIN} {SAM}"
    ),
    # every model of the peer table is one such run per model and seed
    "python train.py experiment=peer model=lstm seed=1 "
    "hydra.run.dir=multirun/peer_all/lstm_seed1": Run(extra=TRAIN),
    "python -m cpidlm.training.leader experiment=peer hydra.run.dir=outputs/leaders/peer": Run(
        extra=LEADER
    ),
    "python evaluate.py runs_dir=multirun/peer eval.setting=pair eval.stride=1 "
    "eval.horizons=[1,5,10,20]": Run(extra=EVAL),
    "python evaluate.py runs_dir=multirun/peer eval.setting=pair-predicted-leader "
    "eval.leader_model=outputs/leaders/peer eval.stride=1 eval.horizons=[1,5,10,20]": Run(
        extra=EVAL
    ),
    # Causal discovery
    "python -m cpidlm.causal.discover data=ngsim_i80_platoons": Run(extra=DISCOVER),
    "python -m cpidlm.causal.discover causal.objective=adversarial": Run(extra=DISCOVER),
    "python benchmarks/sam_recovery.py --graphs holdout": Run(
        extra="--nruns 1 --set train_steps=100 --set average_steps=50"
    ),
    "python benchmarks/sam_bivariate.py --benefits 0.5": Run(
        extra="--nruns 1 --seeds 1000 --set train_steps=100 --set average_steps=50"
    ),
    # Driver analytics and energy
    "python train.py model=prarx data=ngsim_i80_pairs": Run(extra=TRAIN),
    "python evaluate.py eval.setting=pair": Run(extra=EVAL),
    "python -m cpidlm.drivers.analyze": Run(extra="clustering.n_init=2"),
    "python -m cpidlm.energy.compare data=ngsim_i80_platoons models.cpidlm.run=<run>": Run(
        fill={"<run>": "{cpidlm}"}
    ),
    # least-squares PrARX: the simulation-error refinement of prarx_se takes some 40 s per
    # driver (tested on synthetic pairs in tests/drivers/test_personal.py)
    "python -m cpidlm.drivers.personal": Run(
        extra="idm.n_design=32 idm.max_iter=5 prarx.model=prarx"
    ),
    "python -m cpidlm.drivers.ekf_recorded learned.run=<run>": Run(
        extra="calibration.n_design=16 calibration.max_iter=3 noise.trials=2 "
        "noise.observations=40 noise.converge_by=30 noise.calibration.n_design=8 "
        "noise.calibration.max_iter=2",
        fill={"<run>": "{cpidlm}"},
    ),
    # Export and simulation
    "python export.py run=outputs/runs/<run>": Run(fill={"outputs/runs/<run>": "{cpidlm}"}),
    "python export.py run=outputs/runs/<idm run>": Run(
        fill={"outputs/runs/<idm run>": "multirun/tables/idm_seed0"}
    ),
    "python export.py export.source=ekf dataset=ngsim_i80_pairs": Run(),
    "python export.py export.source=calibration "
    "export.calibration_file=outputs/calibration/idm.json run=<run>": Run(
        fill={"<run>": "{cpidlm}"}
    ),
    "python export.py run=<run> dataset=ngsim_i80_pairs export.sumo.check.enabled=true": Run(
        extra="export.sumo.check.platoons=2", fill={"<run>": "{cpidlm}"}
    ),
    "python scripts/readme_commands.py --mirror <a copy of the data root, or its URL>": Skip(
        "this list itself"
    ),
    'python simulate.py "runs={cpidlm:<run>,idm:<run>,lstm:<run>}" '
    '"exported={cpidlm_exported:<run>}"': Run(
        fill={
            "cpidlm_exported:<run>": "cpidlm_exported:{cpidlm}",
            "cpidlm:<run>": "cpidlm:{cpidlm}",
            "idm:<run>": "idm:multirun/tables/idm_seed0",
            "lstm:<run>": "lstm:{lstm}",
        }
    ),
    # the tables' runs hold an idm run: no calibration of an idm_calibrated reference
    "python -m cpidlm.simulation.stability runs_dir=multirun/tables": Run(),
    # Learned drivers inside SUMO, online
    "python -m cpidlm.simulation.sumo_online scenario=recorded run=outputs/runs/<run>": Run(
        extra="scenario.max_platoons=1", fill={"outputs/runs/<run>": "{cpidlm}"}
    ),
    "python -m cpidlm.simulation.sumo_online run=outputs/runs/<run> "
    '"exported=[outputs/runs/<run>]"': Run(
        extra="scenario.duration=30 scenario.seeds=[0] references=[exported,krauss]",
        fill={"outputs/runs/<run>": "{cpidlm}"},
    ),
    "python -m cpidlm.simulation.sumo_online scenario=highway run=outputs/runs/<run>": Run(
        extra="scenario.duration=60 scenario.warmup=30 references=[krauss]",
        fill={"outputs/runs/<run>": "{cpidlm}"},
    ),
    'python -m cpidlm.simulation.driver_stability "exports={cpidlm: [outputs/runs/<run>]}"': Run(
        fill={"outputs/runs/<run>": "{cpidlm}"}
    ),
}

# the command blocks of README.md: fenced blocks whose lines start with a command
_COMMAND = re.compile(r"^(python|OMP_NUM_THREADS=\S+ torchrun|torchrun|pip|export)\b")


def readme_commands(readme: Path) -> list[str]:
    """The README's commands in order: continuation lines joined, trailing comments and
    surrounding blanks removed (lines of a block that are not commands, e.g. the layout
    listing, are not commands)."""
    text = readme.read_text()
    out: list[str] = []
    for block in re.findall(r"^```[a-z]*\n(.*?)^```", text, flags=re.S | re.M):
        for line in re.sub(r"\\\n\s*", " ", block).splitlines():
            command = re.sub(r"\s+#\s.*$", "", line).strip()
            if _COMMAND.match(command):
                out.append(re.sub(r"\s+", " ", command))
    return out


def check_plan(commands: list[str]) -> list[str]:
    """Problems: README commands without a plan entry and plan entries not in README."""
    problems = [f"not in the plan: {c}" for c in commands if c not in PLAN]
    problems += [f"not in README.md: {c}" for c in PLAN if c not in commands]
    return problems


def _newest(folder: Path, before: set[Path]) -> Path | None:
    new = [p for p in folder.glob("*") if p.is_dir() and p not in before]
    return max(new, key=lambda p: p.stat().st_mtime) if new else None


def _fill(command: str, step: Run, saved: dict[str, str]) -> str:
    for placeholder in sorted(step.fill, key=len, reverse=True):
        command = command.replace(placeholder, step.fill[placeholder].format(**saved))
    if command.startswith("pip install"):  # the set-up line: the package is installed
        command = command.split("&&", 1)[1].strip()
        command = command.replace("python train.py", f"python train.py {TRAIN}", 1)
        command = command.replace("python evaluate.py", f"python evaluate.py {EVAL}", 1)
    return f"{command} {step.extra}".strip()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--readme", type=Path, default=Path("README.md"))
    parser.add_argument("--mirror", default=None, help="mirror= of the fetch commands")
    parser.add_argument("--list", action="store_true", help="print the plan, run nothing")
    parser.add_argument("--from", dest="start", type=int, default=1, help="first command")
    parser.add_argument("--to", dest="stop", type=int, default=None, help="last command")
    parser.add_argument("--log", type=Path, default=None, help="also append results here")
    args = parser.parse_args(argv)
    commands = readme_commands(args.readme)
    problems = check_plan(commands)
    if problems:
        print("\n".join(problems), file=sys.stderr)
        return 2
    if args.list:
        for i, command in enumerate(commands, start=1):
            step = PLAN[command]
            what = f"skip ({step.reason})" if isinstance(step, Skip) else f"+ {step.extra}"
            print(f"[{i}] {command}\n    {what}")
        return 0
    # the runs earlier commands wrote, kept so that --from N continues a stopped pass
    saves_file = Path("outputs") / "readme_commands_runs.json"
    saved: dict[str, str] = json.loads(saves_file.read_text()) if saves_file.exists() else {}
    saved["mirror"] = args.mirror or ""
    rows: list[tuple[int, str, str, float]] = []
    # the checkout's package (benchmarks/*.py import it), installed or not
    path = os.pathsep.join(p for p in (os.getcwd(), os.environ.get("PYTHONPATH")) if p)
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": path}
    total = time.perf_counter()
    for i, readme_command in enumerate(commands, start=1):
        step = PLAN[readme_command]
        if i < args.start or (args.stop is not None and i > args.stop):
            continue
        if isinstance(step, Skip):
            rows.append((i, readme_command, f"skipped: {step.reason}", 0.0))
            print(f"[{i}] skipped: {readme_command}\n    ({step.reason})", flush=True)
            continue
        if "{mirror}" in "".join(step.fill.values()) and not args.mirror:
            rows.append((i, readme_command, "skipped: no --mirror given", 0.0))
            continue
        try:
            command = _fill(readme_command, step, saved)
        except KeyError as err:
            rows.append((i, readme_command, f"not run: needs {err} from an earlier command", 0.0))
            print(f"[{i}] not run: needs {err}: {readme_command}", flush=True)
            continue
        if step.mirror and args.mirror:
            command += f" mirror={args.mirror}"
        saves = Path(step.saves_from)
        before = set(saves.glob("*")) if step.save else set()
        if step.before and subprocess.run(step.before, shell=True, env=env).returncode != 0:
            rows.append((i, step.before, "not run: its preparation failed", 0.0))
            continue
        print(f"[{i}] $ {command}", flush=True)
        start = time.perf_counter()
        status = subprocess.run(command, shell=True, env=env, executable="/bin/bash").returncode
        seconds = time.perf_counter() - start
        print(f"[{i}] exit {status} in {seconds:.1f} s", flush=True)
        rows.append((i, command, f"exit {status}", seconds))
        if step.save and status == 0:
            new = _newest(saves, before)
            if new is not None:
                saved[step.save] = str(new)
                saves_file.write_text(json.dumps(saved, indent=1))
    lines = ["", "| # | command | result | wall time (s) |", "|---|---|---|---|"]
    lines += [f"| {i} | `{c}` | {r} | {s:.1f} |" for i, c, r, s in rows]
    lines.append(f"\ntotal {time.perf_counter() - total:.0f} s")
    print("\n".join(lines))
    if args.log:
        with args.log.open("a") as f:
            f.write("\n".join(lines) + "\n")
    failed = [r for r in rows if r[2].startswith(("exit", "not run")) and r[2] != "exit 0"]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
