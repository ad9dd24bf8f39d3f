# Fits in about one to two minutes on a 2-core laptop CPU with the synthetic default
epochs: 12
batch_size: 256
lr: 2.0e-3
lr_decay: none        # none | cosine: from lr at the first epoch to lr_min_fraction * lr at the last
lr_min_fraction: 0.05
weight_decay: 0.0
future: 50
train_stride: 5
eval_stride: 5
# loss = speed_weight * speed term + gap_weight * gap term; each term weighs the per-step
# MSEs as train.objective says (below), and so does the validation score that picks the
# best checkpoint and drives early stopping
speed_weight: 1.0
gap_weight: 1.0     # both terms are relative to the reference model: equal weights
objective:
  # horizon_balanced: the mean over `horizons` of the pooled MSE over steps 1..h divided by
  # the `reference` model's pooled MSE over 1..h on the training windows, so every protocol
  # horizon counts the same (a model as good as constant acceleration everywhere scores 1
  # per quantity). mean: the plain mean over all steps, in which steps 1-5 of 50 weigh
  # 0.25 % of the squared error and the short horizons are lost
  # (cpidlm/training/objective.py). Chosen on validation (docs/model_choices.md,
  # "Training").
  kind: horizon_balanced
  horizons: [1, 5, 10, 20, 30, 50]
  reference: constant_acceleration   # constant_acceleration | constant_speed
  reference_windows: 4096            # training windows the reference errors come from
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
# measurement-noise augmentation (cpidlm/data/history_inputs.py): each training window, with
# probability `probability`, gets white noise of a std drawn uniformly from
# [0, position_noise] m on its history positions, and the noise of their differences on
# speed and acceleration (validation windows never do); levels: draw the std from these
# values instead; smoother: the noisy windows then smoothed as eval.inputs.smoother smooths
# them ({method: kalman, jerk_noise: 1.0}: a Kalman smoother told each window's noise std)
augment:
  position_noise: 0.0
  probability: 0.5
  levels: null
  smoother: null
# moving average of the weights (decay per optimiser step; 0: off) that validation, the
# best checkpoint and early stopping use (cpidlm/training/averaging.py)
weight_average: 0.0
