# @package _global_
# The training budget of the paper-table experiments on NGSIM I-80 platoons: up to about
# 15 minutes per model on a 2-core CPU with one torch thread (docs/protocol.md; RESULTS.md states
# the measured time of every run). Every model gets the same data, windows and budget.
#   python train.py experiment=paper model=cpidlm seed=0
defaults:
  - override /data: ngsim_i80_platoons

train:
  # 20 epochs with early stopping (patience 3) and a constant learning rate, chosen on
  # validation (docs/model_choices.md, "Training")
  epochs: 20
  batch_size: 256
  lr: 2.0e-3
  future: 50          # training horizon F: the longest evaluated horizon
  train_stride: 2     # 18.2k of the 36.4k stride-1 training windows per epoch
  eval_stride: 5
  max_train_windows: 0
  max_val_windows: 0  # all 2270 validation windows
  patience: 3
  gap_weight: 1.0     # horizon-balanced objective (cpidlm/configs/train/default.yaml)
  grad_clip: 1.0

hydra:
  sweep:
    subdir: ${hydra.job.num}_${data.name}_${model.name}_seed${seed}
