import pytest
import torch

from cpidlm.nn.gate import AdaptiveGate, fuse
from cpidlm.nn.liquid import LiquidCell, LiquidStack
from cpidlm.nn.sequence import build_sequence_model, head_column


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


@pytest.mark.parametrize("layers", [1, 2, 3])
def test_liquid_wavefront_encoding_equals_stepping_through_the_history(layers):
    stack = LiquidStack(5, 6, layers=layers, dt=0.1).double()
    seq = torch.randn(4, 9, 5, dtype=torch.float64)
    start = [torch.randn(4, 6, dtype=torch.float64) for _ in range(layers)]
    state = start
    for t in range(seq.shape[1]):
        _, state = stack.step(seq[:, t], state)
    for got, expected in zip(stack.run(seq, start), state, strict=True):
        torch.testing.assert_close(got, expected, rtol=1e-12, atol=1e-12)


def test_liquid_step_is_one_cell_per_layer():
    stack = LiquidStack(3, 4, layers=2, dt=0.2)
    x, state = torch.randn(2, 3), [torch.randn(2, 4), torch.randn(2, 4)]
    first = stack.cells[0](x, state[0])
    out, new = stack.step(x, state)
    torch.testing.assert_close(new[0], first)
    torch.testing.assert_close(out, stack.cells[1](first, state[1]))


def test_lstm_stepper_equals_the_lstm_cells():
    model = build_sequence_model("lstm", 5, hidden_size=8, layers=2)
    x, state = torch.randn(3, 5), model.encode(torch.randn(3, 6, 5))
    out, new = model.step(x, state)
    h0, c0 = model.cells[0](x, state[0])
    h1, c1 = model.cells[1](h0, state[1])
    torch.testing.assert_close(out, h1)
    torch.testing.assert_close(new[0][1], c0)
    torch.testing.assert_close(new[1][1], c1)


def test_head_column_is_the_transposed_weight_of_a_one_output_head():
    head = torch.nn.Linear(3, 1)
    column = head_column(head)
    assert column.shape == (3, 1) and torch.equal(column, head.weight.t())
    assert column.data_ptr() == head.weight.data_ptr()  # a view: no copy per rollout
    with pytest.raises(ValueError, match="one-output"):
        head_column(torch.nn.Linear(3, 2))
