"""Call the configured reader, repair at the edge, and pass the plausibility rules.

The same for every reader (``data.loader._target_``): the reader's own options go to
it; the edge options below are applied to whatever it returns, in this order, each
change one line of the load report:

1. ``exclude_vehicles``: named vehicles dropped (:mod:`.edge_repairs`; a reader that
   takes the option, the pair manifests, applies it itself with the same matching);
2. laps unwrapped (``data.quality.lap_length``), when a jump split or smoothing follows;
3. ``split_at_jumps``: trajectories cut at position jumps and id swaps;
4. ``smooth``: raw positions smoothed (:mod:`.edge_smoothing`);
5. the plausibility rules (``data.quality``, :mod:`.quality`);
6. the reader's ``negative_gaps`` policy, when it had to wait for 2-5.
"""

from __future__ import annotations

import inspect
import logging
from collections.abc import Mapping
from typing import Any

from hydra.utils import get_method, instantiate

from cpidlm.data.edge_repairs import exclude_vehicles, split_at_jumps
from cpidlm.data.edge_smoothing import smooth_platoons, smoothing_spec
from cpidlm.data.errors import DataError
from cpidlm.data.findings import RAISE, Findings
from cpidlm.data.platoon import Platoon
from cpidlm.data.quality import QualityConfig, apply_gap_policy, check_platoons, unwrap_laps
from cpidlm.data.report import LoadReport, LoadResult

log = logging.getLogger(__name__)

NEW_OPTIONS = ("smooth", "split_at_jumps", "units")
"""Loader keys added after runs were trained: left out of the config (and so of the
cache key and the run's fingerprint) when unset, so older configs keep their key."""

GAP_POLICIES = ("error", "trim", "drop")


def strip_unset_options(loader_cfg: Mapping[str, Any]) -> dict[str, Any]:
    """``loader_cfg`` without the :data:`NEW_OPTIONS` that are unset (null or false)."""
    return {
        k: v for k, v in loader_cfg.items() if not (k in NEW_OPTIONS and (v is None or v is False))
    }


def _parameters(loader_cfg: Mapping[str, Any]) -> Mapping[str, inspect.Parameter]:
    return inspect.signature(get_method(loader_cfg["_target_"])).parameters


def _defer_gap_policy(
    loader_cfg: dict[str, Any], defer: bool
) -> tuple[dict[str, Any], tuple[str, int] | None]:
    """The loader config to call and the gap policy to apply after the quality rules
    (``(negative_gaps, min_steps)``), or None when the reader applies it itself (no
    reason to defer, or a reader whose policy is not one of :data:`GAP_POLICIES`)."""
    params = _parameters(loader_cfg)
    if not defer or "negative_gaps" not in params:
        return loader_cfg, None
    policy = str(loader_cfg.get("negative_gaps", params["negative_gaps"].default))
    if policy not in GAP_POLICIES:
        return loader_cfg, None
    default_steps = params["min_steps"].default if "min_steps" in params else 1
    min_steps = int(loader_cfg.get("min_steps", default_steps))
    return {**loader_cfg, "negative_gaps": "keep"}, (policy, min_steps)


def _edge_repairs(
    platoons: list[Platoon], edge: dict[str, Any], quality: QualityConfig, report: LoadReport
) -> list[Platoon]:
    """Steps 1-4 of the module docstring."""
    platoons = exclude_vehicles(platoons, edge.get("exclude_vehicles"), report)
    smooth = smoothing_spec(edge.get("smooth"))
    if (smooth is not None or edge.get("split_at_jumps")) and quality.lap_length is not None:
        # a lap wrap is a jump of a lap length: unwrapped first, or it is cut or blurred
        platoons = [unwrap_laps(p, quality, report) for p in platoons]
    if edge.get("split_at_jumps"):
        platoons = split_at_jumps(platoons, quality.max_position_jump, report)
    return smooth_platoons(platoons, edge.get("smooth"), report)


def _no_platoons(loader_cfg: Mapping[str, Any], name: str, report: LoadReport) -> DataError:
    where = loader_cfg.get("path") or loader_cfg.get("root") or name
    said = "; ".join(report.lines())
    return DataError(
        where,
        "the reader returned no platoons ("
        + (f"its report: {said}" if said else "it reported nothing: is the file empty?")
        + f"); check data.loader.path, or run python -m cpidlm.data.check target={where}",
    )


def load_checked(
    loader_cfg: Mapping[str, Any], quality: QualityConfig, name: str, sink: Findings = RAISE
) -> LoadResult:
    """Call the configured reader, repair at the edge and pass its platoons through the
    plausibility rules (``data.quality``), the same for every reader (module docstring).

    Args:
        loader_cfg: ``data.loader`` (plain mapping).
        quality: the rules.
        name: the dataset, for messages.
        sink: where the rules send problems: raised at once (loading) or collected (the
            data doctor; the reader then keeps overlapping vehicles for the gap policy to
            report after the rules).

    Raises:
        DataError: the reader's, or the first implausible value (unless collecting).
    """
    call = dict(loader_cfg)
    edge = {k: call.pop(k) for k in ("smooth", "split_at_jumps") if k in call}
    if "exclude_vehicles" in call and "exclude_vehicles" not in _parameters(call):
        edge["exclude_vehicles"] = call.pop("exclude_vehicles")
    smoothing_spec(edge.get("smooth"))  # a bad spec fails before any reading
    # on a ring road the net gaps are only right once laps are unwrapped, and a jump split
    # or a dropped vehicle can end an overlap: the reader then keeps overlapping vehicles
    # and its gap policy is applied after the quality rules
    defer = (
        sink.collect
        or quality.lap_length is not None
        or bool(edge.get("split_at_jumps"))
        or bool(edge.get("exclude_vehicles"))
    )
    call, gap_policy = _defer_gap_policy(call, defer)
    # build a partial and call it ourselves, so a DataError reaches the user unwrapped
    result: LoadResult = instantiate(call, _partial_=True, _convert_="all")()
    if not isinstance(result, LoadResult):
        raise TypeError(
            f"data.loader._target_ must return a LoadResult, got {type(result).__name__}"
        )
    if not result.platoons:
        raise _no_platoons(loader_cfg, name, result.report)
    platoons = _edge_repairs(result.platoons, edge, quality, result.report)
    if not platoons:
        raise _no_platoons(loader_cfg, name, result.report)
    # every reader's output passes the same plausibility rules (data.quality)
    platoons = check_platoons(platoons, quality, result.report, sink)
    if gap_policy is not None:
        policy, min_steps = gap_policy
        platoons = apply_gap_policy(platoons, policy, result.report, min_steps, sink=sink)
    if not sink.collect:  # the summary the data doctor prints, also when loading
        for line in result.report.lines():
            log.info("data %s: %s", name, line)
    return LoadResult(platoons, result.report)
