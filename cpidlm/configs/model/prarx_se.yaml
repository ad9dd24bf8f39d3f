# PrARX identified by its simulation error: the two-stage least squares of model=prarx,
# then every mode's theta refined on the closed-loop error of the shared rollout over
# 10 s windows of the identification data (cpidlm/models/prarx_refine.py), so that the
# identified model does not oscillate or diverge when it drives
defaults:
  - prarx
  - _self_

name: prarx_se
net:
  refine: {horizon: 100, stages: [20, 50], stride: 10, history: 50, iterations: 40,
           gap_weight: 0.1, accel_weight: 0.1, max_windows: 2048}
