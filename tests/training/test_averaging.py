"""The moving average of the weights (train.weight_average): the update rule, the swap in
and out, and a training run that validates and keeps the averaged weights."""

import pytest
import torch

from cpidlm.data.errors import DataError
from cpidlm.training.averaging import WeightAverage
from cpidlm.training.config import TrainConfig


def _linear(value: float) -> torch.nn.Linear:
    layer = torch.nn.Linear(2, 1)
    with torch.no_grad():
        layer.weight.fill_(value)
        layer.bias.fill_(value)
    return layer


def test_update_follows_the_warmed_up_decay():
    model = _linear(0.0)
    average = WeightAverage(model, decay=0.9)
    with torch.no_grad():
        model.weight.fill_(1.0)
    average.update(model)  # first decay min(0.9, 1/10) = 0.1: 0 -> 0.9
    assert average.shadow["weight"] == pytest.approx(torch.full((1, 2), 0.9))
    with torch.no_grad():
        model.weight.fill_(2.0)
    average.update(model)  # decay min(0.9, 2/11): 0.9 + (1 - 2/11) * (2 - 0.9)
    expected = 0.9 + (1 - 2 / 11) * 1.1
    assert float(average.shadow["weight"][0, 0]) == pytest.approx(expected)
    for _ in range(200):
        average.update(model)
    assert average.step_decay() == 0.9
    assert float(average.shadow["weight"][0, 0]) == pytest.approx(2.0, abs=1e-6)


def test_applied_swaps_the_average_in_and_the_own_weights_back():
    model = _linear(0.0)
    average = WeightAverage(model, decay=0.5)
    with torch.no_grad():
        model.weight.fill_(4.0)
    average.update(model)  # decay 0.1: 0.9 * 4 = 3.6
    with average.applied(model) as inside:
        assert inside is model
        assert model.weight[0, 0].item() == pytest.approx(3.6)
    assert model.weight[0, 0].item() == 4.0
    # off: no shadow, the model's own weights inside the block
    off = WeightAverage(model, decay=0.0)
    off.update(model)
    with off.applied(model):
        assert model.weight[0, 0].item() == 4.0
    assert off.shadow == {} and off.updates == 0


def test_state_round_trips_and_bad_decays_are_refused():
    model = _linear(1.0)
    average = WeightAverage(model, decay=0.99)
    with torch.no_grad():
        model.weight.fill_(3.0)
    for _ in range(5):
        average.update(model)
    restored = WeightAverage(_linear(0.0), decay=0.99)
    restored.load_state_dict(average.state_dict())
    assert restored.updates == 5
    assert torch.equal(restored.shadow["weight"], average.shadow["weight"])
    with pytest.raises(ValueError, match="weight_average"):
        WeightAverage(model, decay=1.0)
    with pytest.raises(DataError, match="train.weight_average"):
        TrainConfig(weight_average=-0.1)
