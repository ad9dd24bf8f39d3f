# python -m cpidlm.training.leader [data=<data config>] [leader.epochs=8] [experiment=...]
# The learned leader model (paper eq. 1, cpidlm/models/leader.py): trained on every vehicle
# of the training split (each a possible leader), model selection on the validation split;
# the test split is never read. Writes outputs/leaders/<time>_<data name>/ (leader.pt,
# split.json, leader_summary.json, leader_summary.md); evaluate with
# `python evaluate.py eval.setting=pair-predicted-leader eval.leader_model=<that folder>`.
defaults:
  - paths: default
  - data: synthetic
  - _self_
  - optional experiment: null

seed: 0
# torch CPU threads (0: torch's default); one is fastest for this small recurrent model
threads: 1

leader:
  future: 50                        # F, steps predicted (P is data.history)
  horizons: [1, 5, 10, 20, 30, 50]  # the loss and the selection score balance these
  stride: 2                         # steps between training window starts
  val_stride: 5                     # steps between validation window starts
  epochs: 24                        # chosen on validation (docs/model_choices.md)
  batch_size: 256
  lr: 2.0e-3
  grad_clip: 1.0
  # loss = (speed term + position_weight * position term) / (1 + position_weight); each
  # term is the mean over horizons of the pooled MSE over steps 1..h divided by constant
  # acceleration's on the same split (1: as good as constant acceleration)
  position_weight: 0.1
  patience: 5               # epochs without a better validation score before stopping
  time_budget_s: 900        # stop training after this many seconds (then select and save)
  max_train_windows: null   # a seeded subsample of the training windows per epoch (null: all)
  max_val_windows: null     # the first validation windows only (null: all)
  model:                    # cpidlm.models.leader.LeaderSettings
    hidden_size: 48
    layers: 2
    cell_dt: 0.1
    tau_min: 0.1            # s, bounds of the learned driver response time constant
    tau_max: 3.0
    tau_init: 0.5

hydra:
  run:
    dir: ${paths.root}/outputs/leaders/${now:%Y-%m-%d_%H-%M-%S-%f}_${data.name}
  job:
    name: leader        # the log file: <run folder>/leader.log
    chdir: false
