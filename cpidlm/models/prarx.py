"""PrARX with input delay as a predictor (Wilhelem et al. 2017): a baseline of the ``pair``
and ``platoon`` settings, identified on the training split without gradient training.

The identification is :func:`cpidlm.drivers.prarx.identify_prarx` (two stages: modes
by multinomial logistic regression on an acceleration-based classification, then the
modes' ARX parameters by least squares). Prediction is closed-loop through the shared
rollout: at every future step the acceleration callback appends the current predicted
state to short histories of the model's output (acceleration) and inputs (range, range
rate, adjusted inverse headway), reads the regressor at the input delay, and returns the
softmax-weighted ARX output. Before the prediction time the histories hold the recorded
window history (accelerations as speed differences, the integrator's convention), after
it the model's own applied accelerations and predicted states.

``python train.py model=prarx data=ngsim_i80_pairs`` identifies it (``setup``) and saves
the parameters as buffers in the checkpoint; ``python evaluate.py`` evaluates it like any
other model.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from cpidlm.data.errors import DataError
from cpidlm.data.platoon import Platoon
from cpidlm.data.windows import Normalizer, WindowBatch
from cpidlm.drivers.arx import ARXStructure, channels, driver_series, regressor_from_buffers
from cpidlm.drivers.prarx import PAPER_MODE_BOUNDS, Decimation, PrARXModel, identify_prarx
from cpidlm.models.base import Predictor
from cpidlm.models.prarx_refine import RefineSettings, refine_by_simulation
from cpidlm.physics.rollout import AccelerationFn, PlatoonState

if TYPE_CHECKING:
    from cpidlm.data.datamodule import PreparedData

log = logging.getLogger(__name__)


def parse_mode_bounds(
    bounds: Sequence[Sequence[float | None]] | None,
) -> tuple[tuple[float, float], ...]:
    """Mode intervals from a config (``null`` = unbounded); None gives Table II's three."""
    if bounds is None:
        return PAPER_MODE_BOUNDS
    out = []
    for pair in bounds:
        lo, hi = pair
        out.append((-np.inf if lo is None else float(lo), np.inf if hi is None else float(hi)))
    return tuple(out)


def training_series(
    platoons: Sequence[Platoon], inputs: Sequence[str]
) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(acceleration, inputs)`` of every follower of ``platoons``."""
    return [driver_series(p, i, inputs) for p in platoons for i in range(1, p.n_vehicles)]


class PrARXPredictor(Predictor):
    """Input-delay PrARX driver-vehicle model.

    Args:
        n_modes: number of ARX modes s (3 in the paper).
        delay_s: input delay tau, s (0.3 s); rounded to whole steps of ``dt``.
        p: output (acceleration) lags, starting at the delay (1: eq. 4's ``Acceleration``).
        q: input order (q + 1 lags of every input; 0: eq. 4).
        inputs: input channels (:data:`cpidlm.drivers.arx.CHANNELS`); eq. 4: range, range
            rate and adjusted inverse headway time = ``gap, dv, inv_headway``.
        bias: the constant 1 of ``phi = [r; 1]``.
        mode_bounds: acceleration interval of each mode, m/s^2, ``null`` for unbounded
            (default Table II).
        theta_method: ``cluster`` or ``joint`` (see :mod:`cpidlm.drivers.prarx`).
        ridge, logistic_l2: regularisation of the two stages.
        accel_bounds: the output is clamped to this physical range, m/s^2.
        decimation: learning-data decimation settings (``cell_width``, ``max_factors``, see
            :class:`~cpidlm.drivers.prarx.Decimation`); None: every sample.
        refine: after the least squares, refine the modes on their closed-loop simulation
            error (:mod:`cpidlm.models.prarx_refine`; keys of
            :class:`~cpidlm.models.prarx_refine.RefineSettings`); None: least squares only.
        dt, normalizer: see :class:`~cpidlm.models.base.Predictor` (no normalisation is used).
    """

    name = "prarx"
    needs_training = False

    def __init__(
        self,
        n_modes: int = 3,
        delay_s: float = 0.3,
        p: int = 1,
        q: int = 0,
        inputs: Sequence[str] = ("gap", "dv", "inv_headway"),
        bias: bool = True,
        mode_bounds: Sequence[Sequence[float | None]] | None = None,
        theta_method: str = "cluster",
        ridge: float = 1e-4,
        logistic_l2: float = 1e-3,
        accel_bounds: Sequence[float] = (-9.0, 5.0),
        decimation: Mapping[str, Any] | None = None,
        refine: Mapping[str, Any] | None = None,
        dt: float = 0.1,
        normalizer: Normalizer | None = None,
    ) -> None:
        super().__init__(dt=dt, normalizer=normalizer)
        self.structure = ARXStructure(
            p=p, q=q, delay=int(round(delay_s / dt)), inputs=tuple(inputs), bias=bias
        )
        self.mode_bounds = parse_mode_bounds(mode_bounds)
        if len(self.mode_bounds) != n_modes:
            raise ValueError(
                f"model.net.mode_bounds has {len(self.mode_bounds)} intervals for n_modes={n_modes}"
            )
        self.theta_method, self.ridge, self.logistic_l2 = (
            theta_method,
            float(ridge),
            float(logistic_l2),
        )
        self.accel_bounds = (float(accel_bounds[0]), float(accel_bounds[1]))
        self.decimation = None
        if decimation is not None:
            d = dict(decimation)
            if "max_factors" in d:
                d["max_factors"] = tuple(int(f) for f in d["max_factors"])
            self.decimation = Decimation(**d)
        self.refine = RefineSettings.from_config(refine)
        n = self.structure.n_regressors
        self.register_buffer("theta", torch.zeros(n_modes, n))
        self.register_buffer("eta", torch.zeros(n_modes, n))
        self.register_buffer("identified", torch.tensor(False))

    # -- identification -------------------------------------------------------------------
    def load_model(self, model: PrARXModel) -> None:
        """Take the parameters of an identified model (same structure and mode count)."""
        if model.structure != self.structure or model.theta.shape != tuple(self.theta.shape):
            raise ValueError(
                f"PrARX model {model.structure} with {model.n_modes} modes does not match this "
                f"predictor ({self.structure}, {self.theta.shape[0]} modes)"
            )
        self.theta.copy_(torch.as_tensor(model.theta, dtype=self.theta.dtype))
        self.eta.copy_(torch.as_tensor(model.eta, dtype=self.eta.dtype))
        self.identified.fill_(True)

    @classmethod
    def from_model(cls, model: PrARXModel, dt: float = 0.1, **kwargs) -> PrARXPredictor:
        """A predictor driven by an identified model (e.g. a per-driver ARX, one mode)."""
        s = model.structure
        bounds = kwargs.pop("mode_bounds", None)
        if bounds is None and model.n_modes != len(PAPER_MODE_BOUNDS):
            bounds = [[None, None]] * model.n_modes  # the bounds only matter for identification
        predictor = cls(
            n_modes=model.n_modes,
            delay_s=s.delay * dt,
            p=s.p,
            q=s.q,
            inputs=s.inputs,
            bias=s.bias,
            mode_bounds=bounds,
            dt=dt,
            **kwargs,
        )
        predictor.load_model(model)
        return predictor

    def identify(
        self,
        platoons: Sequence[Platoon],
        prior: PrARXModel | None = None,
        prior_samples: float = 0.0,
    ) -> PrARXModel:
        """Identify on ``platoons`` (every follower) and take the parameters; ``prior`` and
        ``prior_samples``: shrink towards another model (:func:`identify_prarx`); with
        ``refine`` set, then refined on the closed-loop error over the same platoons."""
        model = identify_prarx(
            training_series(platoons, self.structure.inputs),
            self.structure,
            self.mode_bounds,
            theta_method=self.theta_method,
            ridge=self.ridge,
            logistic_l2=self.logistic_l2,
            decimation=self.decimation,
            prior=prior,
            prior_samples=prior_samples,
        )
        self.load_model(model)
        if self.refine is not None:
            info = refine_by_simulation(self, platoons, self.refine)
            model = PrARXModel(model.structure, self.model().theta, model.eta,
                               {**model.info, "refine": info})  # fmt: skip
        return model

    def setup(self, data: PreparedData, run_dir: Path) -> None:
        """Identify on the training split only (docs/protocol.md) and write the parameters."""
        if not data.splits["train"]:
            raise DataError(data.name, "PrARX is identified on the training split, which is empty")
        model = self.identify(data.splits["train"])
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "prarx_identification.json").write_text(json.dumps(model.to_dict(), indent=1))
        log.info("PrARX identified on the training split: %s", model.info)

    def model(self) -> PrARXModel:
        """The identified parameters as a :class:`~cpidlm.drivers.prarx.PrARXModel`."""
        return PrARXModel(
            self.structure,
            self.theta.detach().double().numpy(),
            self.eta.detach().double().numpy(),
        )

    # -- closed-loop prediction -----------------------------------------------------------
    def acceleration_fn(self, batch: WindowBatch) -> tuple[AccelerationFn, dict[str, list]]:
        if not bool(self.identified):
            raise RuntimeError("PrARX is not identified: call setup()/identify() or load a run")
        s = self.structure
        hist = batch.history_features()  # (B, m, P, 5)
        n_y = max(s.output_lags, default=0)
        n_u = max(s.input_lags, default=0)  # input samples kept before the current one
        if batch.history < max(n_y + 1, n_u + 1):
            raise ValueError(
                f"PrARX needs {max(n_y, n_u) + 1} history steps for its lags; the batch has "
                f"{batch.history}"
            )
        p = batch.history
        # outputs y_j (applied over [j, j+1]) up to j = t - 1: speed differences of the
        # history, as the rollout applies accelerations; inputs up to t - 1 (step 0 appends t)
        v_hist = batch.v[:, 1:, p - 1 - n_y : p]
        buf = {
            "y": torch.diff(v_hist, dim=-1) / self.dt,
            "u": channels(hist[..., p - 1 - n_u : p - 1, :], s.inputs),
        }
        lo, hi = self.accel_bounds
        extras: dict[str, list] = {"mode_prob": []}

        def accel(step: int, state: PlatoonState) -> torch.Tensor:
            if step > 0 and n_y:  # the acceleration applied over the last step
                buf["y"] = torch.cat([buf["y"][..., 1:], state.a[:, 1:, None]], dim=-1)
            u_now = channels(state.features(), s.inputs)  # (B, m, n_inputs)
            u_all = torch.cat([buf["u"], u_now[..., None, :]], dim=-2)
            buf["u"] = u_all[..., 1:, :]
            phi = regressor_from_buffers(buf["y"], u_all, s)  # (B, m, n)
            prob = torch.softmax(phi @ self.eta.T, dim=-1)
            extras["mode_prob"].append(prob)
            out = (prob * (phi @ self.theta.T)).sum(dim=-1)
            return out.clamp(lo, hi)

        return accel, extras
