# CPIDLM with the data branch's linear highway (cpidlm/nn/highway.py: a linear forecast of
# the first 5 s from the last 5 s, fitted by ridge least squares on the training split
# before training) and a gate that may give the data branch the whole command (k_max 1.0).
# Everything else is configs/model/cpidlm.yaml.
# Validation (seed 0 unless stated; the horizon-balanced score, lower is better):
#   peer split:  0.648 against CPIDLM's 0.697 (k_max 1.0 alone 0.722, the highway at
#                k_max 0.4 0.667); pair speed RMSE at K = 10 / 20: 0.074 / 0.172 against
#                0.077 / 0.184.
#   group split: 0.955, 0.812 and 0.932 (seeds 0-2, mean 0.900) against CPIDLM's 0.943,
#                0.897 and 0.961 (mean 0.934); but two of its seeds stop at epoch 1-3, and
#                their speed RMSE at h = 10 is 0.075-0.076 against CPIDLM's 0.070-0.071.
#                Too spread to replace the default until its early stopping is settled.
defaults:
  - cpidlm
  - _self_

name: cpidlm_h
net:
  data_branch:
    highway: {history: 50, future: 50, ridge: 1.0}
  gate: {hidden_size: 16, k_max: 1.0}
