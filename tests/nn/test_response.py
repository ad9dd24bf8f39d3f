"""The driver response time: bounded, starting at its initial value, per driver."""

import pytest
import torch

from cpidlm.nn.response import ResponseTime


def test_tau_starts_at_init_for_every_driver_and_stays_in_bounds():
    torch.manual_seed(0)
    module = ResponseTime(5, low=0.1, high=3.0, init=0.5)
    history = torch.randn(7, 50, 5)
    assert torch.allclose(module(history), torch.full((7,), 0.5), atol=1e-6)
    with torch.no_grad():
        module.weight.fill_(50.0)
    tau = module(history * 10)
    assert ((tau >= 0.1) & (tau <= 3.0)).all() and tau.std() > 0  # drivers differ


def test_global_tau_is_one_learned_value():
    module = ResponseTime(5, init=1.0, per_driver=False)
    assert module.weight is None
    tau = module(torch.randn(4, 10, 5))
    assert torch.allclose(tau, torch.full((4,), 1.0), atol=1e-6)
    tau.sum().backward()
    assert module.bias.grad is not None and module.bias.grad.abs() > 0


@pytest.mark.parametrize(
    ("low", "high", "init"), [(0.0, 3.0, 0.5), (1.0, 0.5, 0.7), (0.1, 3.0, 3.0)]
)
def test_bad_bounds_are_refused(low, high, init):
    with pytest.raises(ValueError, match="model.net.response"):
        ResponseTime(5, low=low, high=high, init=init)
