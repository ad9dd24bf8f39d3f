import pytest
import torch

from cpidlm.nn.cgat import CausalGraphAttention

CHAIN = torch.tensor(
    [  # v_lead -> dv -> a, gap -> a, v -> dv (A[j, i] = edge j -> i)
        [0, 0, 0, 0, 0.9],
        [0, 0, 0, 0, 0.7],
        [0, 0, 0, 0, 0],
        [0, 0, 0.8, 0, 0],
        [0, 0, 0.6, 0, 0],
    ]
)


def test_attention_follows_the_causal_neighbourhood():
    layer = CausalGraphAttention(CHAIN, embed_dim=4, out_dim=3, heads=2)
    alpha = layer.attention(torch.randn(7, 5))
    assert alpha.shape == (7, 2, 5, 5)
    torch.testing.assert_close(alpha.sum(-1), torch.ones(7, 2, 5))
    # node a (2) listens to its causes gap (3) and dv (4) and itself, not to v_lead or v
    assert (alpha[:, :, 2, [0, 1]] == 0).all() and (alpha[:, :, 2, [2, 3, 4]] > 0).all()
    # v_lead (0) has no causes: it attends only to itself
    torch.testing.assert_close(alpha[:, :, 0, 0], torch.ones(7, 2))
    out = layer(torch.randn(7, 5))
    assert out.shape == (7, 5, 6) and (out >= 0).all()


def test_swapping_the_causal_matrix_changes_attention():
    torch.manual_seed(0)
    layer = CausalGraphAttention(CHAIN, embed_dim=4, out_dim=3)
    x = torch.randn(16, 5)
    before = layer.attention(x)
    layer.set_causal_matrix(CHAIN.T.contiguous())
    after = layer.attention(x)
    assert not torch.allclose(before, after)
    # same edges, other strengths: the beta term alone moves the weights
    layer.set_causal_matrix(CHAIN)
    base = layer.attention(x)
    layer.set_causal_matrix(CHAIN * 2)
    assert not torch.allclose(base, layer.attention(x))


def test_beta_is_learned():
    torch.manual_seed(0)
    layer = CausalGraphAttention(CHAIN, embed_dim=4, out_dim=3)
    beta0 = layer.beta.item()
    opt = torch.optim.SGD(layer.parameters(), lr=0.5)
    x = torch.randn(32, 5)
    loss = layer(x)[:, 2].sum()
    loss.backward()
    assert layer.beta.grad is not None and layer.beta.grad.abs() > 0
    opt.step()
    assert layer.beta.item() != beta0


def test_gradcheck_double_precision():
    layer = CausalGraphAttention(CHAIN, embed_dim=3, out_dim=2, heads=2).double()
    x = torch.randn(3, 5, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(layer, (x,), eps=1e-6, atol=1e-5)


def test_rejects_bad_matrices():
    with pytest.raises(ValueError, match="square"):
        CausalGraphAttention(torch.zeros(5, 4))
    with pytest.raises(ValueError, match="non-negative"):
        CausalGraphAttention(-torch.ones(5, 5))


def _reference_cgat(layer, values):
    """Eq. 7-9 written out directly, per node: embed, project, score, mask, aggregate."""
    n, heads, d = layer.n_nodes, layer.heads, layer.out_dim
    h = values[..., None] * layer.embed_weight + layer.embed_bias  # (N, n, embed)
    wh = layer.project(h).view(*values.shape, heads, d)  # (N, n, heads, d)
    score_r = torch.einsum("nihd,hd->nhi", wh, layer.att_receiver)
    score_s = torch.einsum("njhd,hd->nhj", wh, layer.att_sender)
    logits = torch.nn.functional.leaky_relu(
        score_r[..., :, None] + score_s[..., None, :], layer.negative_slope
    )
    logits = (logits + layer.beta * layer.causal_prior).masked_fill(
        ~layer.neighbourhood, float("-inf")
    )
    alpha = torch.softmax(logits, dim=-1)  # (N, heads, n, n)
    out = torch.relu(torch.einsum("nhij,njhd->nihd", alpha, wh))
    assert out.shape[1] == n
    return alpha, out.flatten(-2)


def test_fast_cgat_equals_the_equations_written_out():
    torch.manual_seed(3)
    layer = CausalGraphAttention(CHAIN, embed_dim=4, out_dim=3, heads=2).double()
    values = torch.randn(11, 5, dtype=torch.float64)
    alpha, out = _reference_cgat(layer, values)
    torch.testing.assert_close(layer.attention(values), alpha, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(layer(values), out, rtol=1e-12, atol=1e-12)
