# Ablation: CPIDLM with an LSTM in place of the liquid network
name: cpidlm_l
net:
  _target_: cpidlm.models.hybrid.HybridPredictor
  physics:
    params: learned
    future: 50
    encoder: {kind: lstm, hidden_size: 64, layers: 1}
    causal: sam
    cgat: {embed_dim: 8, out_dim: 8, heads: 2, beta_init: 1.0}
  data_branch: {kind: lstm, hidden_size: 64, layers: 1}
  fusion: gate
  gate: {hidden_size: 16, k_max: 0.4}
