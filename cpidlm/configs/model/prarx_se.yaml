# PrARX identified by its simulation error: the two-stage least squares of model=prarx,
# then every mode's theta refined on the closed-loop error of the shared rollout over
# windows of 2, 5, 10, 20 and then 40 s of the identification data (each cut to the
# longest recording; cpidlm/models/prarx_refine.py), so that the identified model does
# not oscillate or diverge when it drives (docs/model_choices.md)
defaults:
  - prarx
  - _self_

name: prarx_se
net:
  refine: {horizon: 400, stages: [20, 50, 100, 200], stride: 10, history: 50, iterations: 40,
           gap_weight: 0.1, accel_weight: 0.1, max_windows: 2048}
