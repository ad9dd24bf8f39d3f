"""Online driving in SUMO: real-time factor by fleet size, and single-window latency of
every model beside constant acceleration's, each from one run (not a timed test).

Real-time factor: a ring road with N controlled cars (the Sugiyama ring's spacing,
230 m / 22 cars, so the circumference grows with N) at dt = 0.1 s, one torch thread, the
trained run (or an untrained CPIDLM) driving every car online
(:mod:`cpidlm.simulation.sumo_online`). RTF = simulated seconds / wall seconds over the
steps after the warm-up (every car driven), split into the driver's time (observation
buffer, encoding, plan steps) and SUMO's (its step and the TraCI / libsumo calls).

Latency: one 6-vehicle platoon window, P = 50 history steps, 50 steps ahead, batch 1, one
thread, for every model config (untrained weights: latency does not depend on their
values), measured in turn in the same process, each as a ratio to constant acceleration's
(median of ``--repeats`` calls). The load average is printed before and after.

    python benchmarks/bench_sumo_online.py [--run <run folder>] [--vehicles 22,100,1000]
        [--duration 60] [--replan 10] [--backend libsumo] [--repeats 100] [--out <file.md>]

``--out`` also writes the tables as Markdown: the real-time factor with the command, revision
and load in that file, the latencies beside it (``<name>_latency.md``).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch

from cpidlm.config_dir import CONFIG_DIR, group_config
from cpidlm.data.synthetic import generate_platoons
from cpidlm.data.windows import Normalizer, make_windows
from cpidlm.export.sumo.network import write_ring_network
from cpidlm.export.sumo.run import sumo_command
from cpidlm.export.sumo.settings import SumoSettings
from cpidlm.reporting import git_revision
from cpidlm.simulation.online import OnlineDriver
from cpidlm.simulation.sumo_online import SumoOnline, start_sumo
from cpidlm.simulation.sumo_ring import RingSettings, ring_vtypes, write_ring_routes
from cpidlm.training.runs import build_model, load_run

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_inference import load_average, measure  # noqa: E402  (the benchmarks' helpers)


class TimedDriver(OnlineDriver):
    """An :class:`OnlineDriver` that adds up the wall time of its steps."""

    seconds = 0.0

    def step(self, obs, known=None):
        start = time.perf_counter()
        out = super().step(obs, known)
        self.seconds += time.perf_counter() - start
        return out


def ring_rtf(model, vehicles: int, duration: float, replan: int, backend: str) -> dict:
    """RTF of ``vehicles`` online cars on a ring over ``duration`` s after the warm-up."""
    spacing = 230.0 / 22
    settings = RingSettings(vehicles=vehicles, circumference=spacing * vehicles,
                            duration=duration + 6.0)  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        net = write_ring_network(work, settings.circumference, settings.speed_limit)
        vtypes = ring_vtypes(settings, work / "vtypes.rou.xml")
        routes = write_ring_routes(settings, ["ring_IDM"] * vehicles, work / "ring.rou.xml")
        sumo = SumoSettings()
        cmd = sumo_command(net, [vtypes, routes], work / "sumo.log", sumo, settings.duration + 1)
        conn = start_sumo([*cmd, "--time-to-teleport", "-1"], backend)
        driver = TimedDriver(model, history=50, replan=replan)
        online = SumoOnline(conn, driver, record=False)
        try:
            conn.simulationStep()
            for _ in range(60):  # warm-up: history, then every car driven
                online.step()
            driver.seconds = 0.0
            steps = int(round(duration / sumo.step_length))
            start = time.perf_counter()
            driven = 0
            for _ in range(steps):
                driven += len(online.step())
            wall = time.perf_counter() - start
        finally:
            conn.close()
    return {
        "vehicles": vehicles, "simulated_s": duration, "wall_s": wall,
        "rtf": duration / wall, "driver_share": driver.seconds / wall,
        "driven_share": driven / (steps * vehicles), "collisions": online.collisions,
    }  # fmt: skip


def latencies(repeats: int) -> dict[str, float]:
    """Median single-window forward time (ms) of every model config, one thread (models
    that must be identified from data first are skipped, with a line)."""
    platoons = generate_platoons(n_platoons=4, duration=20.0, seed=0).platoons
    windows = make_windows(platoons, history=50, future=50, stride=50, kind="platoon")
    one = windows.gather([0])
    norm = Normalizer.fit(platoons)
    names = sorted(
        p.stem for p in (CONFIG_DIR / "model").glob("*.yaml") if not p.stem.startswith("_")
    )
    out = {}
    for name in names:
        model = build_model(group_config("model", name), dt=0.1, normalizer=norm).eval()
        try:
            out[name] = 1e3 * statistics.median(measure(lambda m=model: m(one), repeats))
        except RuntimeError as err:  # a model identified from data only (PrARX)
            print(f"  {name}: skipped ({err})")
    return out


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--run", default=None, help="trained run folder (default: untrained CPIDLM)"
    )
    parser.add_argument("--vehicles", default="22,100,1000")
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--replan", type=int, default=10)
    parser.add_argument("--backend", default="libsumo")
    parser.add_argument("--repeats", type=int, default=100)
    parser.add_argument("--out", default=None, help="Markdown file for the tables")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    load_before = load_average()
    print(f"load average before: {load_before}")
    if args.run:
        model = load_run(Path(args.run))[0]
        label = args.run
    else:
        platoons = generate_platoons(n_platoons=4, duration=20.0, seed=0).platoons
        model = build_model(group_config("model", "cpidlm"), 0.1, Normalizer.fit(platoons))
        label = "untrained cpidlm"
    print(f"real-time factor, {label}, replan {args.replan}, backend {args.backend}:")
    rows = []
    for n in (int(v) for v in args.vehicles.split(",")):
        row = ring_rtf(model, n, args.duration, args.replan, args.backend)
        rows.append(row)
        print(f"  {n:5d} cars: RTF {row['rtf']:7.2f} (wall {row['wall_s']:.1f} s for "
              f"{row['simulated_s']:g} s; driver {100 * row['driver_share']:.0f} % of it; "
              f"{100 * row['driven_share']:.0f} % car-steps driven; "
              f"{row['collisions']} collisions)")  # fmt: skip
    lat = latencies(args.repeats)
    base = lat["constant_acceleration"]
    print("single-window latency (6 vehicles, P = 50, 50 steps, batch 1, 1 thread):")
    for name, ms in sorted(lat.items(), key=lambda kv: kv[1]):
        print(f"  {name:>22}: {ms:8.2f} ms  ({ms / base:6.1f} x constant acceleration)")
    load_after = load_average()
    print(f"load average after: {load_after}")
    if args.out:
        write_markdown(Path(args.out), label, args, rows, lat, (load_before, load_after))
    return {"rtf": rows, "latency_ms": lat, "ratio": {k: v / base for k, v in lat.items()}}


def write_markdown(path: Path, label: str, args, rows, lat, loads) -> None:
    """The two tables with the command, git revision and load averages."""
    base = lat["constant_acceleration"]
    lines = [
        f"- command: `python benchmarks/bench_sumo_online.py {' '.join(sys.argv[1:])}`",
        f"- git revision: `{git_revision()}`",
        f"- driver: {label}, replan {args.replan}, backend {args.backend}, one torch thread",
        f"- load average (1, 5, 15 min) before / after: {loads[0]} / {loads[1]} (2 cores)",
        "",
        f"Real-time factor over {args.duration:g} simulated s after the warm-up, every car "
        "driven online (ring road at the Sugiyama spacing):",
        "",
        "| controlled cars | real-time factor | wall s | driver's share of it | collisions |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r['vehicles']} | {r['rtf']:.1f} | {r['wall_s']:.1f} | "
                     f"{100 * r['driver_share']:.0f} % | {r['collisions']} |")  # fmt: skip
    latency = [f"Single-window latency (6 vehicles, P = 50, 50 steps ahead, batch 1, one "
               f"thread; median of {args.repeats} calls, models in turn in the process above):",
               "", "| model | ms | x constant acceleration |", "|---|---|---|"]  # fmt: skip
    for name, ms in sorted(lat.items(), key=lambda kv: kv[1]):
        latency.append(f"| {name} | {ms:.2f} | {ms / base:.1f} |")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    path.with_name(f"{path.stem}_latency.md").write_text("\n".join(latency) + "\n")


if __name__ == "__main__":
    main()
