"""SUMO networks built by ``netconvert`` from plain node and edge files: the export check's
straight single-lane road (:data:`ROAD_EDGE`) and the ring road of online driving
(:data:`RING_EDGES`)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np

from cpidlm.data.errors import DataError
from cpidlm.export.sumo.xml_files import float_attribute
from cpidlm.sumo_binaries import find_sumo


def run_netconvert(
    net: Path, inputs: list[str], netconvert: str | None = None, internal_links: bool = True
) -> Path:
    """``netconvert`` from plain input files (``inputs``: its ``--*-files`` options) to
    ``net``, without turnarounds; ``internal_links=False`` also without junction-internal
    lanes (a vehicle's leader across a junction is then on the next edge). Returns ``net``.

    Raises:
        DataError: naming ``net`` with netconvert's message when it fails.
    """
    cmd = [netconvert or find_sumo("netconvert"), *inputs, "--output-file", str(net),
           "--no-turnarounds", "true"]  # fmt: skip
    if not internal_links:
        cmd += ["--no-internal-links", "true"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0 or not net.exists():
        raise DataError(net, f"netconvert failed: {done.stderr.strip()[-500:]}")
    return net


ROAD_EDGE = "road"
"""Id of the road's one edge."""


def write_straight_network(
    folder: str | Path, length: float, speed: float = 60.0, netconvert: str | None = None
) -> Path:
    """A straight single-lane road ``road`` of ``length`` m and speed limit ``speed`` m/s,
    from plain node and edge files through ``netconvert``; returns the ``.net.xml``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    nodes, edges, net = folder / "road.nod.xml", folder / "road.edg.xml", folder / "road.net.xml"
    nodes.write_text(
        "<nodes>\n"
        '  <node id="start" x="0" y="0"/>\n'
        f'  <node id="end" x="{float_attribute(length)}" y="0"/>\n'
        "</nodes>\n"
    )
    edges.write_text(
        "<edges>\n"
        f'  <edge id="{ROAD_EDGE}" from="start" to="end" numLanes="1" '
        f'speed="{float_attribute(speed)}"/>\n'
        "</edges>\n"
    )
    return run_netconvert(net, ["--node-files", str(nodes), "--edge-files", str(edges)], netconvert)


RING_EDGES = ("ring_north", "ring_south")
"""Ids of the ring road's two edges, each half of the circumference."""


def write_ring_network(
    folder: str | Path,
    circumference: float,
    speed: float = 30.0,
    lanes: int = 1,
    netconvert: str | None = None,
) -> Path:
    """A circular road of ``circumference`` m (two half-circle edges of :data:`RING_EDGES`,
    each given its exact length; no internal junction lanes, so a vehicle's drive around
    it is exactly ``circumference``), speed limit ``speed`` m/s; returns the ``.net.xml``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    radius = circumference / (2 * np.pi)
    nodes, edges, net = folder / "ring.nod.xml", folder / "ring.edg.xml", folder / "ring.net.xml"
    nodes.write_text(
        "<nodes>\n"
        f'  <node id="east" x="{float_attribute(radius)}" y="0"/>\n'
        f'  <node id="west" x="{float_attribute(-radius)}" y="0"/>\n'
        "</nodes>\n"
    )

    def half(start: float) -> str:
        angles = start + np.linspace(0.0, np.pi, 33)[1:-1]
        return " ".join(f"{radius * np.cos(t):.3f},{radius * np.sin(t):.3f}" for t in angles)

    lines = []
    for edge, (src, dst, start) in zip(
        RING_EDGES, (("east", "west", 0.0), ("west", "east", np.pi)), strict=True
    ):
        lines.append(
            f'  <edge id="{edge}" from="{src}" to="{dst}" numLanes="{int(lanes)}" '
            f'speed="{float_attribute(speed)}" length="{float_attribute(circumference / 2)}" '
            f'shape="{radius * np.cos(start):.3f},0 {half(start)} '
            f'{-radius * np.cos(start):.3f},0"/>'
        )
    edges.write_text("<edges>\n" + "\n".join(lines) + "\n</edges>\n")
    inputs = ["--node-files", str(nodes), "--edge-files", str(edges)]
    return run_netconvert(net, inputs, netconvert, internal_links=False)
