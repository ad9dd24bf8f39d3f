# Fits in about one to two minutes on a 2-core laptop CPU with the synthetic default
epochs: 12
batch_size: 256
lr: 2.0e-3
weight_decay: 0.0
future: 50
train_stride: 5
eval_stride: 5
speed_weight: 1.0   # loss = speed_weight MSE(speed) + gap_weight MSE(gap) over the horizon
gap_weight: 0.1
grad_clip: 1.0
patience: 3
max_train_windows: 12000
max_val_windows: 4096
# last.pt (the resume state) every this many optimiser steps and at every epoch end
checkpoint_every: 50
time_budget_s: 0        # stop after the epoch in which this many seconds passed (0: off)
deterministic: true     # torch.use_deterministic_algorithms (bit-identical resumes on CPU)
histograms: true        # TensorBoard histograms of IDM parameters and gate k (validation)
# fine-tune: start from the best weights (and normalisation statistics) of this run folder
init_from: null
curriculum:             # horizon curriculum: loss over the first h steps, h growing
  enabled: false
  start: 10             # h at epoch 0, steps
  epochs: 5             # epochs until h = future
