# python evaluate.py eval.<key>=...  (docs/protocol.md; cpidlm/evaluation/command.py)
# pair | platoon | platoon-predicted-leader | pair-predicted-leader (docs/protocol.md prediction
# settings; the last two predict the front vehicle's future with leader_model below)
setting: pair
split: test
# all | steady | oscillation: evaluate only the windows of one regime (rule below).
# Table 3 analogue: eval.setting=platoon eval.regime=oscillation (on a held-out split/dataset)
regime: all
horizons: [1, 5, 10, 15, 20, 25, 30, 50]
stride: 5            # evaluation windows start every 5 steps
batch_size: 1024
reference_rows: true # constant speed and constant acceleration rows in every table
# the rollout's collision guard (cpidlm/physics/rollout.py): no follower is driven within
# 0.1 m of the vehicle ahead; false turns it off for every row (each model's own gaps)
guard: true
# extra rows of fused models (gate or fixed fusion) predicting with one branch alone, the
# same weights: physics (k = 0) and/or data (k = 1), e.g. eval.branches=[physics,data]
branches: []
# an extra row per model with two or more runs: the mean trajectory of its runs (the seeds),
# "<model> (ensemble of N)" (cpidlm/models/ensemble.py); it costs N trainings
ensemble: false
# what every model (and the leader model) reads of each window's history; the errors are
# measured against the recorded future (cpidlm/data/history_inputs.py). position_noise: std
# of white noise added to every history position, m, with the noise of its differences on
# speed and acceleration (a raw recording's); smoother: the history positions smoothed
# within each window (causal: the history only), speed and acceleration from them.
# The default, {method: kalman, position_noise: auto, jerk_noise: 0.3}, smooths only the
# windows that need it, each told its own noise: white position noise estimated above
# 0.003 m, or speeds / accelerations off their positions' differences by more than
# 0.1 m/s / 0.2 m/s^2, and above twice what the runs' training data carried (the synthetic
# set's 0.05 m: its windows are read as they are); every window of the project's real data
# sets is read as recorded (their estimates stay below 0.0011 m). Chosen, with its
# jerk_noise, on the peer split's validation platoons (docs/model_choices.md, "Evaluation
# inputs"). Other smoothers: {method: kalman, position_noise: <m>, jerk_noise: <m/s^3>}
# (every window, told that noise) or {method: savgol, window: <s>, polyorder: 3}; null
# reads every history as recorded (with noise: the output folder is labelled
# noise<m>-raw). The output folder's name gets the noise and a non-default
# smoother, e.g. platoon-test-noise0.3-kalman.
inputs:
  position_noise: 0.0
  seed: 0
  smoother: {method: kalman, position_noise: auto, jerk_noise: 0.3}
out_dir: null        # default: <run, runs_dir or the runs' parent>/eval/<setting>-<split>[-<regime>]
# platoon-predicted-leader and pair-predicted-leader only: f_1 of paper eq. 1, the leader's
# future from its own history. constant_speed | constant_acceleration, the run folder (or
# its leader.pt) of a learned leader model (python -m cpidlm.training.leader, a liquid
# network; a warning is logged when it was trained on other data than the evaluated), or
# {_target_: ...} building a cpidlm.models.leader.LeaderModel. The paper does not say
# what f_1 is. Of the two
# extrapolations from the leader's own history, holding its last acceleration predicts the
# leader better on the validation splits (docs/model_choices.md, "Evaluation inputs"), so
# it is the default.
leader_model: constant_acceleration
# regime rule (cpidlm/evaluation/regimes.py): a window is an oscillation window if its
# front vehicle's speed range over history + future >= speed_range, or its minimum
# acceleration <= min_accel; steady otherwise
regimes:
  speed_range: 4.0   # m/s
  min_accel: -2.0    # m/s^2
# errors by each follower's recorded speed at the prediction time (paper Figs. 12-13):
# lower bin edges in m/s, the last bin open above; the figure shows RMSE over steps 1..horizon
speed_bins:
  edges: [0, 5, 10, 15, 20]
  horizon: 30
figures:
  enabled: true
  window: null          # index among the evaluated windows for the trajectory figures;
                        # null: the largest front-vehicle speed range among the fullest windows
  parameters: true      # Figs. 8-9 for models that emit learned IDM parameters
  parameter_stride: 5   # steps between windows for the learned-parameter sequences
  driver: null          # driver of Fig. 9; null: the one with the most parameter rows
