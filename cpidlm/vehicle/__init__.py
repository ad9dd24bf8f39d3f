"""Vehicle state estimation on a five-degree-of-freedom non-linear bicycle model.

- :mod:`~cpidlm.vehicle.params`: parameters and named layouts (states, inputs, tyre);
- :mod:`~cpidlm.vehicle.tyres`: linear and Fiala tyre forces;
- :mod:`~cpidlm.vehicle.dynamics`: the 5-DOF model and its integrators;
- :mod:`~cpidlm.vehicle.manoeuvre`: drivers, rear-wheel steer, disturbance, noise;
- :mod:`~cpidlm.vehicle.filter`: the vehicle EKF (plain and tyre-adaptive) on the
  package's EKF core :mod:`cpidlm.estimation.kalman`;
- :mod:`~cpidlm.vehicle.closed_loop`: plants, drivers and filters in one batch;
- :mod:`~cpidlm.vehicle.experiment`: ``python -m cpidlm.vehicle.experiment``;
- :mod:`~cpidlm.vehicle.slip_sweep`: ``python -m cpidlm.vehicle.slip_sweep``, the bounded
  wheel spin and both filter tunings against the paper's Table 7.
"""

from cpidlm.vehicle.dynamics import derivative, propagate
from cpidlm.vehicle.filter import FilterModel, VehicleEKF
from cpidlm.vehicle.params import INPUT, STATE, TYRE, TyreParams, VehicleParams

__all__ = [
    "INPUT",
    "STATE",
    "TYRE",
    "FilterModel",
    "TyreParams",
    "VehicleEKF",
    "VehicleParams",
    "derivative",
    "propagate",
]
