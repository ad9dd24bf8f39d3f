import pytest
import torch

from cpidlm.nn.gate import AdaptiveGate, fuse
from cpidlm.nn.liquid import LiquidCell, LiquidStack
from cpidlm.nn.sequence import build_sequence_model


def test_liquid_cell_is_one_euler_step_of_its_ode():
    cell = LiquidCell(3, 4, dt=0.1)
    x, h = torch.randn(2, 3), torch.randn(2, 4)
    target = torch.tanh(cell.recurrent_map(h) + cell.input_map(x))
    torch.testing.assert_close(cell(x, h), h + 0.1 * (-h + target))
    # dt = 1 jumps to the target: h_new = tanh(...)
    cell.dt = 1.0
    torch.testing.assert_close(cell(x, h), target)


def test_liquid_stack_feeds_layers_upward_and_gradchecks():
    stack = LiquidStack(3, 4, layers=2, dt=0.2).double()
    x = torch.randn(2, 3, dtype=torch.float64, requires_grad=True)
    state = stack.initial_state(2, x)
    out, new = stack.step(x, state)
    torch.testing.assert_close(out, new[1])
    assert torch.autograd.gradcheck(lambda z: stack.step(z, state)[0], (x,))


@pytest.mark.parametrize("kind", ["lstm", "liquid", "transformer"])
def test_sequence_models_share_one_interface(kind):
    model = build_sequence_model(kind, 5, hidden_size=8)
    hist = torch.randn(3, 12, 5)
    state = model.encode(hist)
    assert model.summary(state).shape == (3, 8)
    out, state = model.step(torch.randn(3, 5), state)
    assert out.shape == (3, 8) and torch.isfinite(out).all()


def test_gate_stays_in_its_bounds_and_fuses():
    gate = AdaptiveGate(5, hidden_size=4, k_max=0.4)
    with torch.no_grad():
        gate.head.bias.fill_(50.0)  # saturate upward
    k, _ = gate.step(torch.randn(6, 5), gate.encode(torch.randn(6, 10, 5)))
    assert ((k >= 0) & (k <= 0.4)).all() and k.min() > 0.39
    torch.testing.assert_close(
        fuse(torch.tensor(2.0), torch.tensor(1.0), torch.tensor(0.25)), torch.tensor(1.25)
    )
    with pytest.raises(ValueError, match="k_max"):
        AdaptiveGate(5, k_max=1.5)
