"""The linear highway: zero until fitted, ridge least squares that recovers a linear law."""

import pytest
import torch

from cpidlm.nn.highway import LinearHighway


def test_starts_at_zero_and_reads_only_the_last_steps():
    highway = LinearHighway(n_features=3, history=4, future=6)
    inputs = torch.randn(5, 10, 3)
    assert torch.equal(highway(inputs), torch.zeros(5, 6))
    with torch.no_grad():
        highway.linear.weight.normal_()
    changed = inputs.clone()
    changed[:, :6] += 100.0  # older than the last 4 steps
    assert torch.allclose(highway(inputs), highway(changed))
    with pytest.raises(ValueError, match="history"):
        highway(torch.randn(5, 3, 3))


@pytest.mark.parametrize("form", ["relative", "levels"])
def test_fit_recovers_a_linear_law_and_shrinks_with_the_penalty(form):
    torch.manual_seed(0)
    inputs = torch.randn(2000, 8, 2) * torch.tensor([1.0, 5.0]) + torch.tensor([0.5, -3.0])
    law = torch.randn(8 * 2, 4)
    target = inputs.reshape(2000, -1) @ law + torch.tensor([1.0, -2.0, 0.0, 3.0])
    highway = LinearHighway(n_features=2, history=8, future=6, inputs=form)
    rms = highway.fit(inputs, target, ridge=0.0)
    assert rms < 1e-4
    with torch.no_grad():
        assert torch.allclose(highway(inputs)[:, :4], target, atol=1e-3)
    if form == "levels":  # the weights are the law itself on the raw steps
        assert torch.allclose(highway.linear.weight[:4], law.T, atol=1e-4)
    # the steps beyond the target's keep their weights (zero here)
    assert torch.equal(highway.linear.weight[4:], torch.zeros(2, 16))
    strong = LinearHighway(n_features=2, history=8, future=4, inputs=form)
    assert strong.fit(inputs, target, ridge=1e5) > 10 * rms + 0.1
    assert strong.linear.weight.abs().sum() < highway.linear.weight[:4].abs().sum()
    with pytest.raises(ValueError, match="ridge"):
        strong.fit(inputs, target, ridge=-1.0)


def test_nonlinear_part_starts_at_zero_and_learns_what_the_linear_map_cannot():
    torch.manual_seed(0)
    inputs = torch.randn(3000, 4, 2)
    # the next steps depend on the square of the present value: no linear map has it
    present = inputs[:, -1, 0]
    target = torch.stack([present**2, 0.5 * present**2 + inputs[:, -2, 1]], dim=1)
    linear = LinearHighway(n_features=2, history=4, future=2)
    linear_rms = linear.fit(inputs, target, ridge=0.0)
    highway = LinearHighway(n_features=2, history=4, future=2, hidden=32, dropout=0.0)
    assert highway.fit(inputs, target, ridge=0.0) == pytest.approx(linear_rms, rel=1e-6)
    with torch.no_grad():  # the fitted start is the linear forecast exactly
        assert torch.allclose(highway(inputs), linear(inputs), atol=1e-6)
    # the fit's column statistics standardise the nonlinear part's inputs
    flat = highway._flat(inputs)
    assert torch.allclose(highway.column_mean, flat.mean(0), atol=1e-5)
    assert torch.allclose(highway.column_std, flat.std(0), atol=1e-5)
    optimiser = torch.optim.Adam(highway.nonlinear.parameters(), lr=3e-3)
    for _ in range(300):
        loss = (highway(inputs) - target).pow(2).mean()
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    with torch.no_grad():
        rms = float((highway(inputs) - target).pow(2).mean().sqrt())
    assert rms < 0.3 * linear_rms
    # the statistics travel with the weights
    loaded = LinearHighway(n_features=2, history=4, future=2, hidden=32, dropout=0.0)
    loaded.load_state_dict(highway.state_dict())
    with torch.no_grad():
        assert torch.equal(loaded(inputs), highway(inputs))


def test_nonlinear_part_rejects_bad_sizes():
    with pytest.raises(ValueError, match="hidden"):
        LinearHighway(n_features=2, history=4, future=2, hidden=-1)
    with pytest.raises(ValueError, match="dropout"):
        LinearHighway(n_features=2, history=4, future=2, hidden=8, dropout=1.0)
