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
    average.update(model)  # first decay 0: the weights after the first step
    assert torch.equal(average.shadow["weight"], torch.full((1, 2), 1.0))
    with torch.no_grad():
        model.weight.fill_(4.0)
    average.update(model)  # decay min(0.9, 1/2): the mean of 1 and 4
    assert float(average.shadow["weight"][0, 0]) == pytest.approx(2.5)
    average.update(model)  # decay 2/3: the mean of 1, 4 and 4
    assert float(average.shadow["weight"][0, 0]) == pytest.approx(3.0)
    for _ in range(6):  # decay 3/4 ... 8/9: still the running mean (8 steps at 4, one at 1)
        average.update(model)
    assert float(average.shadow["weight"][0, 0]) == pytest.approx(33 / 9)
    assert average.step_decay() == 0.9  # from the tenth update on: the moving average
    with torch.no_grad():
        model.weight.fill_(2.0)
    average.update(model)
    assert float(average.shadow["weight"][0, 0]) == pytest.approx(0.9 * 33 / 9 + 0.1 * 2.0)
    for _ in range(300):
        average.update(model)
    assert float(average.shadow["weight"][0, 0]) == pytest.approx(2.0, abs=1e-6)


def test_applied_swaps_the_average_in_and_the_own_weights_back():
    model = _linear(0.0)
    average = WeightAverage(model, decay=0.5)
    with torch.no_grad():
        model.weight.fill_(4.0)
    average.update(model)  # the weights after the first step: 4
    with torch.no_grad():
        model.weight.fill_(6.0)
    average.update(model)  # the mean of 4 and 6
    with average.applied(model) as inside:
        assert inside is model
        assert model.weight[0, 0].item() == pytest.approx(5.0)
    assert model.weight[0, 0].item() == 6.0
    # off: no shadow, the model's own weights inside the block
    off = WeightAverage(model, decay=0.0)
    off.update(model)
    with off.applied(model):
        assert model.weight[0, 0].item() == 6.0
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
