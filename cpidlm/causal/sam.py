"""Structural Agnostic Modeling (SAM): learning a causal graph with gated generators.

Own PyTorch implementation of Kalainathan, Goudet, Guyon, Lopez-Paz and Sebag,
"Structural Agnostic Modeling: Adversarial Learning of Causal Graphs" (JMLR 2022), as used
by the CPIDLM paper (section 3.4.1, eq. 4-6).

Model, for ``d`` standardised variables ``X_1 .. X_d``:

- One generator per variable, ``X^_j = f_j(g_{.j} * X, E_j)`` (eq. 4): an MLP whose inputs
  are all variables multiplied by *structural gates* ``g_{ij}`` in {0, 1}, plus its own
  noise ``E_j ~ N(0, I)``. The gate of a variable on its own generator is always 0 (no
  self-loop). Gates are random, ``g_{ij} ~ Bernoulli(sigmoid(theta_{ij}))``, drawn anew
  for every sample; ``theta`` is learned.
- All ``d`` generators run as one batched module: every layer is a batched matrix product
  with weights of shape ``(d, in, out)``.
- ``generator_noise`` sets how the noise enters. ``joint`` (default, SAM's generator)
  feeds it to the MLP beside the gated inputs, so a generator can shape any conditional
  distribution; the dependence between two variables then looks much the same to the
  discriminator in both directions. ``additive`` makes every generator an additive-noise
  model, ``X^_j = f_j(g_{.j} * X) + n_j(E_j)``, with ``n_j`` a small MLP of the noise
  alone (so the noise need not be Gaussian); for non-linear mechanisms with additive
  noise only the causal direction has this form (Hoyer et al., NeurIPS 2008). Measured
  with ``benchmarks/sam_recovery.py`` (nruns 8, threshold 0.5), mean recall / false-edge
  share: 12 tuning graphs 78 % / 21 % (joint) against 80 % / 17 % (additive); 6 held-out
  graphs 67 % / 30 % (joint) against 64 % / 34 % (additive). The gain did not carry over
  to the held-out graphs, so ``joint`` stays the adversarial objective's default. On
  bivariate pairs ``x -> y``
  (two per mechanism, two runs each) both generators orient all four square and cube
  pairs right but at most one of the four tanh and sin pairs: saturating and periodic
  mechanisms are where the orientation errors come from.
- Adversarial fit (the dependence term of eq. 5): *mixed* samples ``(X_{-j}, X^_j)``, in
  which variable ``j`` is replaced by its generated value, are told apart from observed
  samples ``X`` by a discriminator on the joint ``d`` variables. By default there is one
  discriminator head per replaced variable (``discriminator: per_variable``, again one
  batched module), so head ``j`` measures how well generator ``j`` reproduces
  ``p(X_j | X_{-j})``; ``joint`` uses a single head for all mixed samples.
- Generator loss = sum over ``j`` of the non-saturating GAN loss of generator ``j``
  + ``lambda_sparsity * sum_ij sigmoid(theta_ij)`` (the expected number of edges)
  + ``mu_t * h(P)``, ``P = sigmoid(theta)`` with a zero diagonal and ``h`` the acyclicity
  penalty of the later SAM: ``tr(exp(P)) - d`` (``expm``) or its polynomial truncation
  ``sum_{k=1..d} tr(P^k) / k!`` (``poly``). ``h(P) = 0`` exactly when the support of
  ``P`` has no directed cycle. ``mu_t`` is 0 for the first ``dag_start`` fraction of the
  steps, then grows by ``dag_increase`` per step: the gates first find each variable's
  Markov blanket, then are forced into a DAG.
- Gradient of the loss with respect to the gates (``gate_estimator``):
  ``score`` (default) uses that the derivative of the expected loss of generator ``j``
  with respect to ``P[i, j]`` is ``E[loss | g_ij = 1] - E[loss | g_ij = 0]``, estimated
  in every batch from the samples in which the gate was drawn open and closed;
  ``straight_through`` (hard 0/1 Gumbel-sigmoid samples with relaxed gradients; the SAM
  paper trains its gates through a Gumbel-softmax relaxation) and ``relaxed`` (soft
  Gumbel-sigmoid values) differentiate through the network instead. On the dev graphs
  of ``benchmarks/sam_recovery.py`` straight-through recovered about 35 % of the edges
  against about 80 % for ``score``; one reason: its gradient is taken at the drawn
  value, and at a closed gate (input 0) it cannot see the benefit of a parent whose
  effect is even (``x^2``), which orients such edges the wrong way.
- Gate logits are optimised with Adam (``gate_optimizer: adam``), which moves every
  logit at about the same speed. ``tensor_adam`` (:class:`TensorAdam`) keeps one scale for
  the whole gate matrix, so a gate with the larger benefit moves faster; on bivariate
  additive-noise pairs it did not orient edges better (tanh and sin pairs were reversed
  either way: once the acyclicity weight grows, the gate that happens to be more open
  wins), so it is not the default.
- Exact relations (``dv = v_lead - v`` among the car-following variables) would let the
  discriminator become arbitrarily confident, so one gate's benefit could outweigh the
  acyclicity penalty for ever and a cycle survive. Two bounds prevent it: Gaussian
  *instance noise* (``instance_noise``) on every discriminator input, and the clip
  ``score_loss_clip`` on the per-sample losses that the ``score`` estimator compares.
- Adjacency of one run: ``P`` averaged over the last ``average_steps`` steps (the mean
  absolute gate value there). The final estimate averages ``nruns`` runs (eq. 6); run
  ``k`` is seeded with ``seed + k``.

Orientation everywhere in this package: ``A[i, j]`` is the strength of the edge
``i -> j`` (variable ``i`` is an input of the generator of variable ``j``).

Two objectives (``objective``):

- ``adversarial`` is SAM as published (JMLR 2022), described above: the noise input makes
  each ``f_j`` a conditional generative model, and the discriminator compares mixed with
  observed samples. Why it orients tanh and sin edges backwards: a closed gate replaces
  ``X_j`` by a draw from its marginal, so the loss a gate saves measures the dependence
  between ``X_j`` and its parent, which is symmetric; the two directions differ only by
  how well each conditional generator happens to fit. ``gate_benefits`` (run by
  ``benchmarks/sam_bivariate.py --benefits 0.5``) shows it: with every gate held at 0.5
  the reverse gate saved more than the forward one on every tanh and sin pair.
- ``residual`` is the CPIDLM paper's own statement of SAM's loss (its eq. 5): a
  reconstruction error of each ``f_j`` plus ``lambda_dependence`` times the dependence
  between the residual ``X_j - f_j(g_{.j} * X)`` and the inputs, measured adversarially.
  Each generator is a regression (no noise input). The reconstruction term is by default
  ``nll``, the negative log-likelihood of the residual under a learned Gaussian mixture
  per variable (:class:`ResidualDensity`): in a DAG of additive-noise mechanisms the map
  from the data to the residuals has a unit Jacobian, so the sum of these terms is the
  negative log-likelihood of the data when the residuals are independent, and in the
  anti-causal direction it is worse by the information the residual keeps about its
  input (the identifiability of additive-noise models, Hoyer et al. 2008).
  ``log_mse`` (one Gaussian) and ``mse`` (eq. 5 as printed) are simpler variants. The
  dependence discriminator (:func:`dependence_samples`) tells each generator's gated
  inputs with its own residual from the same with the input values of another sample.

``orientation: pairwise`` gives the two directions of a pair one shared probability
(``sigmoid(theta) * sigmoid(+-omega)``, as in ENCO, Lippe et al., ICLR 2022), so the
gradient of ``omega`` is the difference of the two gates' benefits: the direction whose
gate helps more takes the edge, instead of the one that happened to be more open when
the acyclicity weight grew. Longer cycles are still removed by the acyclicity penalty.

Defaults (``configs/causal/sam.yaml``): ``residual`` with ``nll``, ``pairwise``, gates
held for the first 30 % of the steps (``gate_warmup``; with 0.1, edges of steep
mechanisms such as ``x^3`` were reversed inside graphs, plausibly because their
regressions were not yet fitted when the orientations were decided).
``benchmarks/sam_recovery.py`` (nruns 8, threshold 0.5), mean recall / false-edge share:
dev 93 % / 7 %, dev_extra 89 % / 12 %, and 95 % / 7 % on the fresh held-out graphs
(``holdout``, run once); 92 % / 8 % on the earlier held-out graphs (``test``), where the
adversarial objective gave 67 % / 30 %. With ``gate_warmup`` 0.1 the dev graphs gave
74 % / 27 %.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from cpidlm.data.errors import DataError

log = logging.getLogger(__name__)

CHOICES: dict[str, tuple[str, ...]] = {
    "dag_penalty": ("expm", "poly", "none"),
    "gate_estimator": ("score", "straight_through", "relaxed"),
    "discriminator": ("per_variable", "joint"),
    "generator_activation": ("tanh", "leaky_relu", "elu"),
    "generator_noise": ("joint", "additive"),
    "gate_optimizer": ("adam", "tensor_adam"),
    "orientation": ("independent", "pairwise"),
    "objective": ("adversarial", "residual"),
    "reconstruction": ("nll", "log_mse", "mse"),
}


@dataclass(frozen=True)
class SAMConfig:
    """Hyperparameters of SAM (``configs/causal/sam.yaml``).

    Attributes:
        nruns: independent runs averaged (eq. 6); run ``k`` uses seed ``seed + k``.
        seed: base seed (also seeds the subsampling of ``n_samples``).
        n_samples: at most this many samples are used (a seeded random subset without
            replacement); None uses all.
        batch_size: samples per training step; the data must have at least this many.
        train_steps: optimisation steps per run, including the ``average_steps``.
        average_steps: the gate probabilities of the last this many steps are averaged
            into the run's adjacency.
        lr_generator: Adam learning rate of the generator networks.
        lr_discriminator: Adam learning rate of the discriminator.
        lr_gates: learning rate of the gate logits ``theta``.
        gate_optimizer: ``adam`` (per-entry Adam: every gate logit moves at about the same
            speed whatever the size of its gradient) or ``tensor_adam``
            (:class:`TensorAdam`, one second moment for the whole gate matrix, so a gate
            whose parent helps more also opens faster; see the module docstring).
        gate_warmup: fraction of ``train_steps`` during which the gates keep their initial
            probabilities, so the generators learn to use every input before gates close.
        orientation: ``independent`` (SAM: one logit per gate, ``P = sigmoid(theta)``) or
            ``pairwise`` (``P[i, j] = sigmoid(theta[i, j]) * sigmoid(omega[i, j])`` with an
            antisymmetric orientation logit ``omega[j, i] = -omega[i, j]``, so the two
            directions of a pair share one probability mass and the one whose gate helps
            more takes it; see the module docstring).
        generator_hidden: hidden units per layer of each generator.
        generator_layers: hidden layers of each generator.
        generator_activation: ``tanh``, ``leaky_relu`` or ``elu``.
        noise_dim: noise inputs per generator.
        generator_noise: ``joint`` (the noise is one more input of the generator MLP, so
            a generator can shape the conditional distribution freely) or ``additive``
            (``X^_j = f_j(g * X) + n_j(E_j)``, the noise passing through its own small MLP
            ``n_j`` that never sees the parents: an additive-noise model, see the module
            docstring).
        noise_hidden: hidden units of the one-layer noise MLP ``n_j`` (``additive``).
        objective: ``adversarial`` (SAM: generators with noise, the discriminator tells
            mixed from observed samples) or ``residual`` (the CPIDLM paper's eq. 5: each
            generator is a regression of its variable on its gated inputs, fitted by the
            reconstruction error plus ``lambda_dependence`` times an adversarial measure
            of the dependence between its residual and those inputs; see the module
            docstring). ``generator_noise`` and ``noise_*`` apply to ``adversarial`` only.
        reconstruction: ``residual`` objective: ``nll`` (negative log-likelihood of the
            residual under a learned Gaussian mixture per variable, :class:`ResidualDensity`;
            summed over the variables of a DAG with independent residuals it is the
            negative log-likelihood of the data), ``log_mse`` (``log E[(X_j - f_j)^2]``,
            the same with one Gaussian) or ``mse`` (eq. 5 as printed).
        residual_components: Gaussians per variable in the ``nll`` residual density; their
            scales are at least ``instance_noise`` (a bound on the likelihood of an exact
            relation, like the instance noise on the discriminator's inputs).
        lambda_dependence: weight of the dependence term of the ``residual`` objective.
        discriminator: ``per_variable`` (one head per replaced variable) or ``joint``.
        discriminator_hidden: hidden units per layer of the discriminator (per head).
        discriminator_layers: hidden layers of the discriminator.
        lambda_sparsity: weight of the expected number of edges, ``sum sigmoid(theta)``.
        dag_penalty: ``expm`` (trace of the matrix exponential), ``poly`` (its truncation
            at power d) or ``none``.
        dag_start: fraction of ``train_steps`` after which the acyclicity weight grows.
        dag_increase: growth of the acyclicity weight per step after ``dag_start``.
        gate_estimator: ``score``, ``straight_through`` or ``relaxed`` (module docstring).
        score_loss_clip: per-sample generator losses are clipped at this value (nats)
            where the ``score`` estimator compares open and closed gates, so a (nearly)
            deterministic relation, against which the discriminator becomes arbitrarily
            confident, cannot outweigh the acyclicity penalty for ever.
        instance_noise: standard deviation of Gaussian noise added to every sample the
            discriminator sees (observed and mixed alike; standardised units). It bounds
            the discriminator's confidence on exact relations such as ``dv = v_lead - v``.
        gate_temperature: temperature of the Gumbel-sigmoid (``straight_through``,
            ``relaxed``).
        gate_init: initial gate logit (0 = probability 0.5 for every edge).
        threshold: edges with averaged strength ``>= threshold`` form the thresholded
            graph (a fixed value, never tuned per dataset).
        standardise: scale every variable to zero mean and unit variance first.
        num_threads: torch CPU threads during training (restored afterwards); None keeps
            the current setting. One thread is nearly as fast for these small layers and
            does not stall when other jobs share the cores.
    """

    nruns: int = 8
    seed: int = 0
    n_samples: int | None = 20000
    batch_size: int = 256
    train_steps: int = 3000
    average_steps: int = 1000
    lr_generator: float = 0.01
    lr_discriminator: float = 0.001
    lr_gates: float = 0.01
    gate_optimizer: str = "adam"
    gate_warmup: float = 0.3
    orientation: str = "pairwise"
    generator_hidden: int = 20
    generator_layers: int = 2
    generator_activation: str = "tanh"
    noise_dim: int = 1
    generator_noise: str = "joint"
    noise_hidden: int = 8
    objective: str = "residual"
    reconstruction: str = "nll"
    residual_components: int = 5
    lambda_dependence: float = 1.0
    discriminator: str = "per_variable"
    discriminator_hidden: int = 64
    discriminator_layers: int = 2
    lambda_sparsity: float = 0.03
    dag_penalty: str = "expm"
    dag_start: float = 0.3
    dag_increase: float = 0.01
    gate_estimator: str = "score"
    score_loss_clip: float | None = 5.0
    instance_noise: float = 0.05
    gate_temperature: float = 1.0
    gate_init: float = 2.0
    threshold: float = 0.5
    standardise: bool = True
    num_threads: int | None = 1

    def __post_init__(self) -> None:
        where = "causal config"
        positive = (
            "nruns",
            "batch_size",
            "train_steps",
            "average_steps",
            "generator_hidden",
            "noise_dim",
            "noise_hidden",
            "discriminator_hidden",
            "residual_components",
        )
        for name in positive:
            if int(getattr(self, name)) < 1:
                raise DataError(where, f"causal.{name} must be >= 1, got {getattr(self, name)}")
        for name in ("generator_layers", "discriminator_layers"):
            if int(getattr(self, name)) < 0:
                raise DataError(where, f"causal.{name} must be >= 0, got {getattr(self, name)}")
        if self.average_steps > self.train_steps:
            raise DataError(
                where,
                f"causal.average_steps ({self.average_steps}) must not exceed "
                f"causal.train_steps ({self.train_steps})",
            )
        if self.n_samples is not None and self.n_samples < 1:
            raise DataError(where, f"causal.n_samples must be >= 1 or null, got {self.n_samples}")
        for name, allowed in CHOICES.items():
            if getattr(self, name) not in allowed:
                raise DataError(
                    where,
                    f"causal.{name} must be one of {list(allowed)}, got {getattr(self, name)!r}",
                )
        if self.score_loss_clip is not None and not self.score_loss_clip > 0:
            raise DataError(
                where, f"causal.score_loss_clip must be > 0 or null, got {self.score_loss_clip}"
            )
        for name in ("dag_start", "gate_warmup"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                value = getattr(self, name)
                raise DataError(where, f"causal.{name} must be in [0, 1], got {value}")
        for name in (
            "lr_generator",
            "lr_discriminator",
            "lr_gates",
            "gate_temperature",
        ):
            if not getattr(self, name) > 0:
                raise DataError(where, f"causal.{name} must be > 0, got {getattr(self, name)}")
        for name in ("lambda_sparsity", "dag_increase", "instance_noise", "lambda_dependence"):
            if getattr(self, name) < 0:
                raise DataError(where, f"causal.{name} must be >= 0, got {getattr(self, name)}")

    @classmethod
    def from_mapping(cls, cfg: Mapping[str, Any]) -> SAMConfig:
        """Build from a plain mapping (e.g. the Hydra ``causal`` node); ``name`` is ignored.

        Raises:
            DataError: for a key that is not a SAM hyperparameter.
        """
        known = {f.name for f in dataclasses.fields(cls)}
        values = {k: v for k, v in cfg.items() if k != "name"}
        unknown = sorted(set(values) - known)
        if unknown:
            raise DataError(
                "causal config",
                f"unknown SAM setting(s) {unknown}; valid ones are {sorted(known)}",
            )
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


# -- inputs -----------------------------------------------------------------------------


def check_samples(samples: np.ndarray, names: Sequence[str], where: str = "SAM input") -> None:
    """Raise :class:`DataError` unless ``samples`` (n, d) is finite with no constant column.

    Args:
        samples: observations, shape (n, d), one column per variable of ``names``.
        names: variable names, length d (used in the messages).
        where: what the samples are (dataset and split), for the messages.
    """
    if samples.ndim != 2:
        raise DataError(where, f"samples must have shape (n, d), got {samples.shape}")
    n, d = samples.shape
    if len(names) != d:
        raise DataError(where, f"{d} columns but {len(names)} variable names: {list(names)}")
    if len(set(names)) != d:
        raise DataError(where, f"variable names repeat: {list(names)}")
    if d < 2:
        raise DataError(where, f"causal discovery needs at least 2 variables, got {d}")
    if n < 2:
        raise DataError(where, f"causal discovery needs at least 2 samples, got {n}")
    finite = np.isfinite(samples)
    if not finite.all():
        bad = ~finite
        counts = {names[j]: int(bad[:, j].sum()) for j in range(d) if bad[:, j].any()}
        first = int(np.argwhere(bad)[0][0])
        raise DataError(
            where,
            f"NaN or inf values per variable {counts} (first in sample {first}); drop or "
            "fill them before causal discovery",
        )
    std = samples.std(axis=0)
    scale = np.maximum(np.abs(samples).max(axis=0), 1.0)
    constant = [names[j] for j in range(d) if std[j] <= 1e-9 * scale[j]]
    if constant:
        raise DataError(
            where,
            f"variable(s) {constant} are constant over all {n} samples: a constant has no "
            "causal parents or children; drop it or use data in which it varies",
        )


def standardise(samples: np.ndarray) -> np.ndarray:
    """Zero mean, unit variance per column; shape (n, d) -> (n, d)."""
    return (samples - samples.mean(axis=0)) / samples.std(axis=0)


def exact_dependencies(
    samples: np.ndarray, names: Sequence[str], r2_limit: float = 0.9999
) -> list[str]:
    """A note when some variables are (almost) exact linear functions of the others.

    SAM assumes every variable has its own noise; a deterministic relation (such as
    ``dv = v_lead - v``) lets several graphs fit equally well.

    Args:
        samples: shape (n, d).
        names: length d.
        r2_limit: coefficient of determination from which a variable counts as exact.

    Returns:
        One line naming the variables, or an empty list.
    """
    z = standardise(samples)
    exact = []
    for j in range(z.shape[1]):
        design = np.column_stack([np.delete(z, j, axis=1), np.ones(len(z))])
        coef, *_ = np.linalg.lstsq(design, z[:, j], rcond=None)
        if 1.0 - float(np.mean((z[:, j] - design @ coef) ** 2)) >= r2_limit:
            exact.append(names[j])
    if not exact:
        return []
    return [
        f"{exact} are exact linear functions of the other variables (R^2 >= {r2_limit}): "
        "SAM assumes each variable has its own noise, so the edges among them are not "
        "identifiable from the data alone"
    ]


# -- model ------------------------------------------------------------------------------

ACTIVATIONS = {
    "tanh": torch.tanh,
    "leaky_relu": lambda h: F.leaky_relu(h, 0.2),
    "elu": F.elu,
}


class BatchedLinear(nn.Module):
    """``c`` independent linear layers applied at once.

    Input (c, B, in) -> output (c, B, out); weight (c, in, out), bias (c, 1, out).
    """

    def __init__(self, n_channels: int, in_features: int, out_features: int) -> None:
        super().__init__()
        bound = 1.0 / math.sqrt(in_features)
        self.weight = nn.Parameter(torch.empty(n_channels, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(n_channels, 1, out_features))
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x, self.weight)


class BatchedMLP(nn.Module):
    """``c`` independent MLPs ``in -> hidden x layers -> out`` as one module.

    Input (c, B, in) -> output (c, B, out).
    """

    def __init__(
        self,
        n_channels: int,
        in_features: int,
        hidden: int,
        layers: int,
        out_features: int,
        activation: str = "leaky_relu",
    ) -> None:
        super().__init__()
        sizes = [in_features] + [hidden] * layers + [out_features]
        self.layers = nn.ModuleList(
            BatchedLinear(n_channels, a, b) for a, b in zip(sizes[:-1], sizes[1:], strict=True)
        )
        self.activation = ACTIVATIONS[activation]

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        for k, layer in enumerate(self.layers):
            h = layer(h)
            if k < len(self.layers) - 1:
                h = self.activation(h)
        return h


class GatedGenerators(nn.Module):
    """The ``d`` generators of SAM with their structural gates, as one batched module.

    ``theta[i, j]`` is the logit of the gate of variable ``i`` on the generator of variable
    ``j`` (edge ``i -> j``); the diagonal is masked out. ``noise="joint"`` feeds the noise
    into the generator MLP beside the gated inputs; ``noise="additive"`` adds the output of
    a separate noise MLP (``noise_net``) to an MLP of the gated inputs alone; ``"none"``
    makes each generator a deterministic regression (the ``residual`` objective).
    """

    def __init__(
        self,
        n_vars: int,
        hidden: int,
        layers: int,
        noise_dim: int,
        gate_init: float = 0.0,
        activation: str = "tanh",
        noise: str = "joint",
        noise_hidden: int = 8,
        orientation: str = "independent",
        residual_components: int = 0,
        residual_min_scale: float = 0.0,
    ) -> None:
        super().__init__()
        if noise not in (*CHOICES["generator_noise"], "none"):
            raise ValueError(
                f"noise must be one of {[*CHOICES['generator_noise'], 'none']}, got {noise!r}"
            )
        if orientation not in CHOICES["orientation"]:
            raise ValueError(
                f"orientation must be one of {CHOICES['orientation']}, got {orientation!r}"
            )
        self.n_vars = n_vars
        self.noise_dim = noise_dim
        self.noise = noise
        self.theta = nn.Parameter(torch.full((n_vars, n_vars), float(gate_init)))
        # pairwise: only the upper triangle of omega is used, omega[j, i] = -omega[i, j]
        self.omega = (
            nn.Parameter(torch.zeros(n_vars, n_vars)) if orientation == "pairwise" else None
        )
        self.register_buffer("offdiag", 1.0 - torch.eye(n_vars))
        self.register_buffer("upper", torch.triu(torch.ones(n_vars, n_vars), diagonal=1))
        joint = noise == "joint"
        self.net = BatchedMLP(
            n_vars, n_vars + (noise_dim if joint else 0), hidden, layers, 1, activation
        )
        self.noise_net = (
            BatchedMLP(n_vars, noise_dim, noise_hidden, 1, 1, activation)
            if noise == "additive"
            else None
        )
        # the density of each regression's residual (the "nll" reconstruction)
        self.residual_density = (
            ResidualDensity(n_vars, residual_components, residual_min_scale)
            if residual_components > 0
            else None
        )

    def gate_parameters(self) -> list[nn.Parameter]:
        """The gate logits (``theta``, and ``omega`` when pairwise), optimised apart from
        the generator weights."""
        return [self.theta] + ([] if self.omega is None else [self.omega])

    def orientation_logits(self) -> torch.Tensor:
        """Antisymmetric ``omega`` (d, d): ``omega[i, j] = -omega[j, i]`` (pairwise only)."""
        upper = self.omega * self.upper
        return upper - upper.T

    def gate_log_probabilities(self) -> torch.Tensor:
        """``log P`` (d, d); the diagonal is not masked."""
        log_p = F.logsigmoid(self.theta)
        if self.omega is not None:
            log_p = log_p + F.logsigmoid(self.orientation_logits())
        return log_p

    def gate_probabilities(self) -> torch.Tensor:
        """``P[i, j]`` (``sigmoid(theta[i, j])``, times ``sigmoid(omega[i, j])`` when
        pairwise) with a zero diagonal, shape (d, d)."""
        if self.omega is None:
            return torch.sigmoid(self.theta) * self.offdiag
        return self.gate_log_probabilities().exp() * self.offdiag

    def gate_logits(self) -> torch.Tensor:
        """``logit(P)`` (d, d), the logits of the Bernoulli gates; the diagonal is not
        masked."""
        if self.omega is None:
            return self.theta
        log_p = self.gate_log_probabilities()
        return log_p - torch.log1p(-log_p.exp().clamp(max=1.0 - 1e-7))

    def sample_gates(
        self, batch: int, estimator: str = "score", temperature: float = 1.0
    ) -> torch.Tensor:
        """Gate values for a batch, shape (d_gen, B, d_in): ``gates[j, b, i]`` gates
        variable ``i`` into generator ``j`` for sample ``b``; the diagonal is 0.

        ``score``: exact Bernoulli(P) draws, no gradient. ``straight_through``: 0/1
        Gumbel-sigmoid draws with the relaxed gradient. ``relaxed``: Gumbel-sigmoid values
        in (0, 1).
        """
        mask = self.offdiag.T.unsqueeze(1)  # (d, 1, d)
        logits = self.gate_logits().T.unsqueeze(1).expand(self.n_vars, batch, self.n_vars)
        u = torch.rand(logits.shape)
        if estimator == "score":
            return (u < torch.sigmoid(logits.detach())).to(u.dtype) * mask
        u = u.clamp(1e-6, 1 - 1e-6)
        soft = torch.sigmoid((logits + torch.log(u) - torch.log1p(-u)) / temperature)
        if estimator == "straight_through":
            soft = (soft > 0.5).to(soft.dtype) + (soft - soft.detach())  # exact 0/1 values
        return soft * mask

    def forward(self, x: torch.Tensor, gates: torch.Tensor) -> torch.Tensor:
        """Generated value of every variable, from gated inputs and fresh noise.

        Args:
            x: standardised samples, shape (B, d).
            gates: from :meth:`sample_gates`, shape (d, B, d).

        Returns:
            ``X^``, shape (B, d): column ``j`` is generator ``j``'s output.
        """
        gated = x.unsqueeze(0) * gates  # (d, B, d)
        if self.noise == "none":  # a regression of each variable on its gated inputs
            return self.net(gated).squeeze(-1).T
        noise = torch.randn(self.n_vars, x.shape[0], self.noise_dim, dtype=x.dtype)
        if self.noise == "joint":
            return self.net(torch.cat([gated, noise], dim=-1)).squeeze(-1).T
        # additive noise: the noise MLP never sees the parents
        return (self.net(gated) + self.noise_net(noise)).squeeze(-1).T


class ResidualDensity(nn.Module):
    """One Gaussian mixture per variable, the density of its residual (``nll``).

    Parameters per variable ``j`` and component ``k``: weight logit, mean and log scale,
    each of shape (d, K); the means start spread over [-1, 1] (standardised units). Scales
    are at least ``min_scale``: an exact relation (``dv = v_lead - v``) leaves a residual of
    0, whose likelihood would otherwise grow without bound and keep a cycle open.
    """

    def __init__(self, n_vars: int, n_components: int, min_scale: float = 0.0) -> None:
        super().__init__()
        self.log_min_scale = math.log(min_scale) if min_scale > 0 else -math.inf
        start = torch.linspace(-1.0, 1.0, n_components) if n_components > 1 else torch.zeros(1)
        self.weight_logits = nn.Parameter(torch.zeros(n_vars, n_components))
        self.means = nn.Parameter(start.repeat(n_vars, 1))
        self.log_scales = nn.Parameter(torch.full((n_vars, n_components), -0.5))

    def log_prob(self, residual: torch.Tensor) -> torch.Tensor:
        """Log density of each residual, shape (B, d) -> (d, B)."""
        r = residual.T.unsqueeze(-1)  # (d, B, 1)
        log_scales = self.log_scales.clamp(min=self.log_min_scale).unsqueeze(1)
        z = (r - self.means.unsqueeze(1)) / log_scales.exp()
        log_norm = log_scales + 0.5 * math.log(2 * math.pi)
        log_component = -0.5 * z.square() - log_norm
        log_weight = F.log_softmax(self.weight_logits, dim=-1).unsqueeze(1)
        return torch.logsumexp(log_weight + log_component, dim=-1)

    def forward(self, residual: torch.Tensor) -> torch.Tensor:
        """Same as :meth:`log_prob`."""
        return self.log_prob(residual)


class Discriminator(nn.Module):
    """Tells observed samples from mixed ones; one head per variable or one joint head.

    ``per_variable``: head ``j`` (an MLP on all ``d`` variables) scores observed samples
    against the mixed samples in which variable ``j`` was generated.
    ``joint``: one MLP scores all of them.
    """

    def __init__(self, n_vars: int, hidden: int, layers: int, kind: str = "per_variable"):
        super().__init__()
        self.n_vars = n_vars
        self.kind = kind
        self.n_heads = n_vars if kind == "per_variable" else 1
        self.net = BatchedMLP(self.n_heads, n_vars, hidden, layers, 1, "leaky_relu")

    def forward(self, x: torch.Tensor, mixed: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Logits (high = observed) of the observed and the mixed samples.

        Args:
            x: observed batch, shape (B, d).
            mixed: from :func:`mixed_samples`, shape (d, B, d).

        Returns:
            ``(real, fake)``: shapes (heads, B) and (d, B), ``fake[j, b]`` scoring
            ``mixed[j, b]``; ``heads`` is d or 1.
        """
        d, batch = self.n_vars, x.shape[0]
        if self.kind == "per_variable":
            real = self.net(x.unsqueeze(0).expand(d, batch, d)).squeeze(-1)
        else:
            real = self.net(x.unsqueeze(0)).squeeze(-1)
        return real, self.score(mixed)

    def score(self, samples: torch.Tensor) -> torch.Tensor:
        """Logits of ``d`` sets of samples, shape (d, B, d) -> (d, B); set ``j`` goes to
        head ``j`` (``per_variable``) or all to the one head (``joint``)."""
        d, batch, _ = samples.shape
        if self.kind == "per_variable":
            return self.net(samples).squeeze(-1)
        return self.net(samples.reshape(1, d * batch, d)).reshape(d, batch)


class TensorAdam(torch.optim.Optimizer):
    """Adam with one second-moment estimate per parameter *tensor* instead of per entry.

    Per-entry Adam divides each gate logit's gradient by its own running RMS, so all gates
    move at nearly the same rate and the sizes of their benefits (which decide the
    orientation of an edge when the acyclicity penalty forces a choice) are lost. Here the
    momentum ``m`` is per entry and the scale ``v`` is the running mean of the squared
    gradient over the whole tensor: ``theta -= lr * m_hat / (sqrt(v_hat) + eps)``.
    """

    def __init__(self, params, lr: float = 0.01, betas=(0.9, 0.999), eps: float = 1e-8):
        super().__init__(params, {"lr": lr, "betas": betas, "eps": eps})

    @torch.no_grad()
    def step(self, closure=None):  # noqa: D102 (torch.optim.Optimizer.step)
        for group in self.param_groups:
            beta1, beta2 = group["betas"]
            for param in group["params"]:
                if param.grad is None:
                    continue
                state = self.state[param]
                if not state:
                    state["step"] = 0
                    state["m"] = torch.zeros_like(param)
                    state["v"] = torch.zeros((), dtype=param.dtype)
                state["step"] += 1
                state["m"].mul_(beta1).add_(param.grad, alpha=1 - beta1)
                state["v"].mul_(beta2).add_(param.grad.square().mean(), alpha=1 - beta2)
                m_hat = state["m"] / (1 - beta1 ** state["step"])
                v_hat = state["v"] / (1 - beta2 ** state["step"])
                param.sub_(group["lr"] * m_hat / (v_hat.sqrt() + group["eps"]))
        return None


def with_instance_noise(x: torch.Tensor, std: float) -> torch.Tensor:
    """``x`` plus Gaussian noise of standard deviation ``std`` (``x`` itself when 0)."""
    return x + std * torch.randn_like(x) if std > 0 else x


def mixed_samples(x: torch.Tensor, generated: torch.Tensor) -> torch.Tensor:
    """The ``d`` mixed versions of a batch: variable ``j`` replaced by its generated value.

    Args:
        x: observed batch, shape (B, d).
        generated: generator outputs, shape (B, d).

    Returns:
        Shape (d, B, d): ``out[j] = x`` with column ``j`` taken from ``generated``.
    """
    eye = torch.eye(x.shape[1], dtype=x.dtype).unsqueeze(1)  # (d, 1, d)
    return x.unsqueeze(0) * (1.0 - eye) + generated.T.unsqueeze(-1) * eye


def dependence_samples(
    x: torch.Tensor, gates: torch.Tensor, residual: torch.Tensor
) -> torch.Tensor:
    """What the dependence discriminator of the ``residual`` objective sees.

    Sample ``b`` of set ``j`` holds generator ``j``'s gated inputs ``gates[j, b] * x[b]``
    with entry ``j`` (whose gate is always 0) replaced by the residual ``residual[b, j]``.
    Passing ``x`` in a shuffled row order gives the same gate patterns and residuals with
    the input values of other samples: samples from the product of the marginals, which
    the discriminator must tell from the joint ones. The gate pattern stays with its own
    residual, so a closed gate (a larger residual) is not mistaken for dependence.

    Args:
        x: input values, shape (B, d).
        gates: shape (d, B, d), ``gates[j, b, i]`` gating variable ``i`` into generator ``j``.
        residual: ``X_j - f_j``, shape (B, d).

    Returns:
        Shape (d, B, d).
    """
    eye = torch.eye(x.shape[1], dtype=x.dtype).unsqueeze(1)  # (d, 1, d)
    return x.unsqueeze(0) * gates + residual.T.unsqueeze(-1) * eye


def acyclicity(p: torch.Tensor, kind: str = "expm") -> torch.Tensor:
    """Acyclicity penalty of a non-negative (d, d) matrix: 0 iff its support is a DAG.

    ``expm``: ``tr(exp(P)) - d``; ``poly``: ``sum_{k=1..d} tr(P^k) / k!``; ``none``: 0.
    """
    d = p.shape[0]
    if kind == "none":
        return p.new_zeros(())
    if kind == "expm":
        return torch.linalg.matrix_exp(p).diagonal().sum() - d
    total = p.new_zeros(())
    power = torch.eye(d, dtype=p.dtype)
    for k in range(1, d + 1):
        power = power @ p
        total = total + power.diagonal().sum() / math.factorial(k)
    return total


def gate_loss_differences(per_sample_loss: torch.Tensor, gates: torch.Tensor) -> torch.Tensor:
    """``E[loss_j | g_ij = 1] - E[loss_j | g_ij = 0]`` estimated on one batch.

    This is the derivative of generator ``j``'s expected loss with respect to the gate
    probability ``P[i, j]`` (gates are independent Bernoulli draws per sample).

    Args:
        per_sample_loss: loss of generator ``j`` on sample ``b``, shape (d, B).
        gates: the 0/1 gates used, shape (d_gen, B, d_in).

    Returns:
        Shape (d_in, d_gen), i.e. indexed ``[i, j]`` like ``P``; 0 where the batch has no
        open or no closed draw of the gate.
    """
    loss = per_sample_loss.unsqueeze(-1)  # (d, B, 1)
    n_open = gates.sum(dim=1)
    n_closed = gates.shape[1] - n_open
    mean_open = (gates * loss).sum(dim=1) / n_open.clamp(min=1)
    mean_closed = ((1 - gates) * loss).sum(dim=1) / n_closed.clamp(min=1)
    both = (n_open > 0) & (n_closed > 0)
    return torch.where(both, mean_open - mean_closed, torch.zeros_like(mean_open)).T


def clipped_loss_differences(
    per_sample_loss: torch.Tensor, gates: torch.Tensor, clip: float | None
) -> torch.Tensor:
    """:func:`gate_loss_differences` of the detached losses clipped at ``clip`` (nats;
    None: no clip), as the ``score`` estimator compares them; shape (d_in, d_gen)."""
    bounded = per_sample_loss.detach()
    if clip is not None:
        bounded = bounded.clamp(max=clip)
    return gate_loss_differences(bounded, gates)


# -- training ---------------------------------------------------------------------------


def adversarial_step(
    generators: GatedGenerators,
    discriminator: Discriminator,
    opt_d: torch.optim.Optimizer,
    batch: torch.Tensor,
    gates: torch.Tensor,
    instance_noise: float,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """SAM's adversarial fit: one discriminator update, then the generators' loss.

    Returns:
        ``(fit, per_sample, adversarial, discriminator_loss)``: the generators' loss to
        minimise (with gradients), its per-sample terms of shape (d, B) for the score
        estimator, the adversarial loss, and the discriminator's loss.
    """
    mixed = mixed_samples(batch, generators(batch, gates))  # (d, B, d)
    # discriminator: observed -> 1, mixed -> 0 (each head, or the joint one)
    opt_d.zero_grad(set_to_none=True)
    real, fake = discriminator(
        with_instance_noise(batch, instance_noise),
        with_instance_noise(mixed.detach(), instance_noise),
    )
    loss_d = (F.softplus(-real).mean(1) + F.softplus(fake).mean(1)).sum()
    loss_d.backward()
    opt_d.step()
    # generators: fool the discriminator
    discriminator.requires_grad_(False)  # its gradients here would be discarded
    fooled = discriminator.score(with_instance_noise(mixed, instance_noise))
    discriminator.requires_grad_(True)
    per_sample = F.softplus(-fooled)  # (d, B): non-saturating loss of generator j
    adv = per_sample.mean(dim=1).sum()
    return adv, per_sample, adv, loss_d


def residual_step(
    generators: GatedGenerators,
    discriminator: Discriminator,
    opt_d: torch.optim.Optimizer,
    batch: torch.Tensor,
    gates: torch.Tensor,
    cfg: SAMConfig,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """The CPIDLM paper's eq. 5: reconstruction error plus the adversarially measured
    dependence between each residual and its generator's gated inputs.

    Returns:
        As :func:`adversarial_step`; ``adversarial`` is the dependence term.
    """
    residual = batch - generators(batch, gates)  # (B, d)
    squared = residual.square().T  # (d, B)
    mse = squared.mean(dim=1)
    joint = dependence_samples(batch, gates, residual)
    shuffled = dependence_samples(batch[torch.randperm(len(batch))], gates, residual)
    # discriminator: joint -> 1, product of the marginals -> 0
    opt_d.zero_grad(set_to_none=True)
    logit_joint = discriminator.score(with_instance_noise(joint.detach(), cfg.instance_noise))
    logit_product = discriminator.score(
        with_instance_noise(shuffled.detach(), cfg.instance_noise)
    )
    loss_d = (F.softplus(-logit_joint).mean(1) + F.softplus(logit_product).mean(1)).sum()
    loss_d.backward()
    opt_d.step()
    # generators: small residuals that the discriminator cannot tell from independent ones
    discriminator.requires_grad_(False)
    dependence = F.softplus(discriminator.score(with_instance_noise(joint, cfg.instance_noise)))
    discriminator.requires_grad_(True)
    if cfg.reconstruction == "nll":
        per_sample_fit = -generators.residual_density.log_prob(residual)  # (d, B)
        reconstruction = per_sample_fit.mean(dim=1).sum()
    elif cfg.reconstruction == "log_mse":
        reconstruction = mse.log().sum()
        # d log(mse) = d mse / mse: the per-sample terms of the log are scaled squares
        per_sample_fit = squared / mse.detach().unsqueeze(1)
    else:
        reconstruction = mse.sum()
        per_sample_fit = squared
    adv = dependence.mean(dim=1).sum()
    fit = reconstruction + cfg.lambda_dependence * adv
    return fit, per_sample_fit + cfg.lambda_dependence * dependence, adv, loss_d


@dataclass
class SAMRunTrace:
    """What one run did: final losses, the acyclicity of the averaged gates and, when
    asked for, snapshots of the gate probabilities ``{step: (d, d) array}``."""

    seed: int
    seconds: float
    discriminator_loss: float
    adversarial_loss: float
    acyclicity: float
    snapshots: dict[int, np.ndarray] = field(default_factory=dict)


def build_sam(
    d: int, cfg: SAMConfig
) -> tuple[
    GatedGenerators,
    Discriminator,
    torch.optim.Optimizer,
    torch.optim.Optimizer,
    torch.optim.Optimizer,
]:
    """Generators, discriminator and their optimisers (generator weights, gate logits,
    discriminator) for ``d`` variables, initialised from torch's current random state."""
    generators = GatedGenerators(
        d,
        cfg.generator_hidden,
        cfg.generator_layers,
        cfg.noise_dim,
        cfg.gate_init,
        cfg.generator_activation,
        "none" if cfg.objective == "residual" else cfg.generator_noise,
        cfg.noise_hidden,
        cfg.orientation,
        cfg.residual_components if cfg.objective == "residual" and cfg.reconstruction == "nll"
        else 0,
        cfg.instance_noise,  # the residual density's smallest scale, like the instance noise
    )
    discriminator = Discriminator(
        d, cfg.discriminator_hidden, cfg.discriminator_layers, cfg.discriminator
    )
    betas = (0.5, 0.9)
    gate_ids = {id(p) for p in generators.gate_parameters()}
    generator_weights = [p for p in generators.parameters() if id(p) not in gate_ids]
    opt_g = torch.optim.Adam(generator_weights, lr=cfg.lr_generator, betas=betas)
    gate_adam = torch.optim.Adam if cfg.gate_optimizer == "adam" else TensorAdam
    opt_gates = gate_adam(generators.gate_parameters(), lr=cfg.lr_gates, betas=betas)
    opt_d = torch.optim.Adam(discriminator.parameters(), lr=cfg.lr_discriminator, betas=betas)
    return generators, discriminator, opt_g, opt_gates, opt_d


def fit_step(
    generators: GatedGenerators,
    discriminator: Discriminator,
    opt_d: torch.optim.Optimizer,
    batch: torch.Tensor,
    gates: torch.Tensor,
    cfg: SAMConfig,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """One discriminator update and the generators' loss, for ``cfg.objective``
    (:func:`adversarial_step` or :func:`residual_step`)."""
    if cfg.objective == "adversarial":
        return adversarial_step(generators, discriminator, opt_d, batch, gates, cfg.instance_noise)
    return residual_step(generators, discriminator, opt_d, batch, gates, cfg)


def gate_benefits(
    samples: np.ndarray, cfg: SAMConfig, probability: float = 0.5, seed: int = 0
) -> np.ndarray:
    """How much each gate lowers its generator's loss, with every gate held at one
    probability (a diagnostic of what the gate updates see; ``benchmarks/sam_bivariate.py
    --benefits``).

    The generators and the discriminator train for ``cfg.train_steps`` with all gates
    drawn at ``probability`` and never updated; over the last ``cfg.average_steps`` steps
    the per-sample losses (clipped like the score estimator's) give
    ``benefit[i, j] = E[loss_j | g_ij = 0] - E[loss_j | g_ij = 1]`` (nats).

    Args:
        samples: shape (n, d), standardised here when ``cfg.standardise``.
        cfg: SAM settings (the gate settings are ignored).
        probability: the fixed gate probability, in (0, 1).
        seed: seeds initialisation, batches, gates and noise.

    Returns:
        Shape (d, d), indexed ``[i, j]`` like the adjacency; zero diagonal.
    """
    if not 0.0 < probability < 1.0:
        raise ValueError(f"probability must be in (0, 1), got {probability}")
    x = np.asarray(samples, dtype=np.float64)
    x = torch.as_tensor(standardise(x) if cfg.standardise else x, dtype=torch.float32)
    n, d = x.shape
    fixed = dataclasses.replace(
        cfg, gate_init=math.log(probability / (1 - probability)), orientation="independent"
    )
    total = torch.zeros(d, d)
    with torch_settings(cfg), torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        generators, discriminator, opt_g, _, opt_d = build_sam(d, fixed)
        for step in range(cfg.train_steps):
            batch = x[torch.randint(n, (cfg.batch_size,))]
            gates = generators.sample_gates(cfg.batch_size)
            fit, per_sample, _, _ = fit_step(generators, discriminator, opt_d, batch, gates, fixed)
            opt_g.zero_grad(set_to_none=True)
            fit.backward()
            opt_g.step()
            if step >= cfg.train_steps - cfg.average_steps:
                total -= clipped_loss_differences(per_sample, gates, cfg.score_loss_clip)
    return (total / cfg.average_steps).numpy().astype(np.float64)


def train_sam_run(
    samples: torch.Tensor, cfg: SAMConfig, seed: int, snapshot_every: int = 0
) -> tuple[np.ndarray, SAMRunTrace]:
    """One SAM run on standardised samples.

    Args:
        samples: shape (n, d), float32, n >= ``cfg.batch_size``.
        cfg: hyperparameters.
        seed: seeds parameter initialisation, batches, gates and noise.
        snapshot_every: keep the gate probabilities every this many steps (0: never).

    Returns:
        The run's adjacency, shape (d, d), ``A[i, j]`` = mean probability of the gate
        ``i -> j`` over the last ``cfg.average_steps`` steps; and a trace.
    """
    start_time = time.perf_counter()
    n, d = samples.shape
    batch_size = cfg.batch_size
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        generators, discriminator, opt_g, opt_gates, opt_d = build_sam(d, cfg)
        gates_from = int(cfg.gate_warmup * cfg.train_steps)
        dag_from = int(cfg.dag_start * cfg.train_steps)
        average_from = cfg.train_steps - cfg.average_steps
        total = torch.zeros(d, d)
        snapshots: dict[int, np.ndarray] = {}
        loss_d = adv = torch.zeros(())
        for step in range(cfg.train_steps):
            batch = samples[torch.randint(n, (batch_size,))]
            gates = generators.sample_gates(batch_size, cfg.gate_estimator, cfg.gate_temperature)
            fit, per_sample, adv, loss_d = fit_step(
                generators, discriminator, opt_d, batch, gates, cfg
            )
            opt_g.zero_grad(set_to_none=True)
            opt_gates.zero_grad(set_to_none=True)
            p = generators.gate_probabilities()
            loss_g = fit + cfg.lambda_sparsity * p.sum()
            if cfg.gate_estimator == "score":
                diff = clipped_loss_differences(per_sample, gates, cfg.score_loss_clip)
                loss_g = loss_g + (p * diff).sum()
            if step >= dag_from and cfg.dag_penalty != "none":
                mu = cfg.dag_increase * (step - dag_from + 1)
                loss_g = loss_g + mu * acyclicity(p, cfg.dag_penalty)
            loss_g.backward()
            opt_g.step()
            if step >= gates_from:
                opt_gates.step()

            if step >= average_from:
                total += generators.gate_probabilities().detach()
            if snapshot_every and (step + 1) % snapshot_every == 0:
                snapshots[step + 1] = generators.gate_probabilities().detach().numpy().copy()
        adjacency = (total / cfg.average_steps).numpy().astype(np.float64)
    trace = SAMRunTrace(
        seed=seed,
        seconds=time.perf_counter() - start_time,
        discriminator_loss=float(loss_d.detach()) / discriminator.n_heads,
        adversarial_loss=float(adv.detach()) / d,
        acyclicity=float(acyclicity(torch.as_tensor(adjacency), "expm")),
        snapshots=snapshots,
    )
    return adjacency, trace


@dataclass
class SAMResult:
    """Averaged adjacency of several SAM runs.

    Attributes:
        names: variable names, length d.
        matrix: ``A[i, j]`` = strength of edge ``names[i] -> names[j]`` in [0, 1], mean over
            runs (eq. 6), shape (d, d), zero diagonal.
        runs: per-run adjacencies, shape (nruns, d, d).
        traces: one per run.
        n_samples: samples used (after subsampling).
        seconds: wall time of all runs.
        notes: warnings about the data (e.g. exact linear dependencies).
    """

    names: tuple[str, ...]
    matrix: np.ndarray
    runs: np.ndarray
    traces: list[SAMRunTrace]
    n_samples: int
    seconds: float
    notes: list[str] = field(default_factory=list)


@contextlib.contextmanager
def torch_settings(cfg: SAMConfig) -> Iterator[None]:
    """Deterministic algorithms and ``cfg.num_threads`` threads inside; restored after."""
    previous = torch.are_deterministic_algorithms_enabled()
    previous_threads = torch.get_num_threads()
    torch.use_deterministic_algorithms(True)
    if cfg.num_threads is not None:
        torch.set_num_threads(cfg.num_threads)
    try:
        yield
    finally:
        torch.use_deterministic_algorithms(previous)
        torch.set_num_threads(previous_threads)


def subsample(samples: np.ndarray, n_samples: int | None, seed: int) -> np.ndarray:
    """A seeded random subset of at most ``n_samples`` rows, in their original order."""
    if n_samples is None or len(samples) <= n_samples:
        return samples
    rng = np.random.default_rng(seed)
    return samples[np.sort(rng.choice(len(samples), size=n_samples, replace=False))]


def fit_sam(
    samples: np.ndarray,
    names: Sequence[str],
    cfg: SAMConfig | None = None,
    where: str = "SAM input",
) -> SAMResult:
    """Run SAM ``cfg.nruns`` times and average the adjacencies (eq. 6).

    Args:
        samples: observations, shape (n, d), columns in the order of ``names``.
        names: variable names, length d.
        cfg: hyperparameters (defaults of :class:`SAMConfig` when None).
        where: what the samples are, for error messages.

    Returns:
        :class:`SAMResult`; the same inputs and ``cfg`` (seed included) give the same
        matrix.

    Raises:
        DataError: NaN/inf, a constant column, or fewer samples than ``cfg.batch_size``.
    """
    cfg = cfg or SAMConfig()
    samples = np.asarray(samples, dtype=np.float64)
    names = tuple(str(n) for n in names)
    check_samples(samples, names, where)
    samples = subsample(samples, cfg.n_samples, cfg.seed)
    if len(samples) < cfg.batch_size:
        raise DataError(
            where,
            f"{len(samples)} samples, fewer than the batch size {cfg.batch_size}: lower "
            "causal.batch_size or use more data",
        )
    check_samples(samples, names, where + " (subsample)")
    notes = exact_dependencies(samples, names)
    for note in notes:
        log.warning("%s: %s", where, note)
    x = torch.as_tensor(standardise(samples) if cfg.standardise else samples, dtype=torch.float32)
    start = time.perf_counter()
    runs, traces = [], []
    with torch_settings(cfg):
        for k in range(cfg.nruns):
            adjacency, trace = train_sam_run(x, cfg, cfg.seed + k)
            log.info(
                "SAM run %d/%d (seed %d): %.1f s, adversarial loss %.3f, acyclicity %.3g",
                k + 1,
                cfg.nruns,
                trace.seed,
                trace.seconds,
                trace.adversarial_loss,
                trace.acyclicity,
            )
            runs.append(adjacency)
            traces.append(trace)
    stacked = np.stack(runs)
    return SAMResult(
        names=names,
        matrix=stacked.mean(axis=0),
        runs=stacked,
        traces=traces,
        n_samples=len(samples),
        seconds=time.perf_counter() - start,
        notes=notes,
    )
