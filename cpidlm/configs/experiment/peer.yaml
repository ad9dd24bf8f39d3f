# @package _global_
# The peer comparison (docs/protocol.md, "The peer split"): train on the 23 training platoons of
# cpidlm/splits/ngsim-i80-platoons-peer.json (validation: 0.2 of them, whole vehicle groups),
# test on its 15 test platoons, under the budget of experiment=paper, with every training
# window (stride 1: 13.2k windows per epoch; the peer's training split is a third of the
# group split's, whose stride 2 gives 18.2k).
#   python train.py experiment=peer model=cpidlm seed=0
#   python train.py -m experiment=peer model=cpidlm_h,lstm seed=0,1,2    # as in RESULTS.md
# Evaluation, follower speed RMSE pooled over steps 1..K, read at K = 10 and K = 20 (every
# pair window of the test platoons, stride 1; the horizons' largest, 20, sets the windows):
#   python evaluate.py runs_dir=<multirun folder> eval.setting=pair eval.split=test \
#       eval.stride=1 eval.horizons=[1,5,10,20]    # eval.ensemble=true: + each model's seed mean
# and with the leader's future predicted by the learned leader model, as the paper's public
# code was measured:
#   python evaluate.py runs_dir=<multirun folder> eval.setting=pair-predicted-leader \
#       eval.leader_model=<leader run folder> eval.split=test eval.stride=1 \
#       eval.horizons=[1,5,10,20]
defaults:
  - paper

train:
  train_stride: 1
  # trained on all 50 steps over the default horizons (1, 5, 10, 20, 30, 50) of
  # cpidlm/configs/train/default.yaml, like every other table: a run trained on the 20 steps
  # this comparison reads diverges past them (docs/model_choices.md, "Training")
  future: 50

data:
  split:
    method: file
    # a relative path is taken from the package folder cpidlm/ (the split file ships with
    # the package), else from the working directory (paths.root, where outputs go)
    path: splits/ngsim-i80-platoons-peer.json
    val_fraction: 0.2     # of the listed training platoons, in whole vehicle groups
    seed: 0
    weight: steps
    fractions: null       # of method groups (data=ngsim_i80_platoons); unused here

hydra:
  sweep:
    dir: ${paths.root}/multirun/peer/${now:%Y-%m-%d_%H-%M-%S}
#   python -m cpidlm.training.leader experiment=peer     # the learned leader model
