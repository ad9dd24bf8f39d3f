# python -m cpidlm.drivers.personal [data=<data config>] [split=test|all|train|val]
#     [cpidlm_exported.run=<run folder>]
# Personalised driver models and energy (Wilhelem et al. 2017): each pair's first part
# identifies the driver's PrARX and calibrates its IDM, the rest is simulated behind the
# recorded leader, and the road-load energy of the simulated and recorded rests compared.
defaults:
  - paths: default
  - data: ngsim_i80_pairs
  - road_load@vehicle: passenger_car   # cpidlm/configs/road_load/: the vehicle of the road-load model
  - _self_

threads: 1
split: test
fit_fraction: 0.6   # share of each recording that identifies; the rest is simulated
history: 50         # P, steps a window model reads (the cut is at least this far in)
horizon: 50         # steps per forward pass of the closed-loop simulation

# profiles smoothed before everything (cpidlm.data.smoothing): kalman | savgol | none
smoothing: {method: kalman, position_noise: 0.5, jerk_noise: 1.0}

prarx:
  # cpidlm/configs/model/<model>.yaml, with these net settings on top; identified by its
  # simulation error (prarx_se): least squares alone gives models that diverge in closed loop
  model: prarx_se
  net:
    decimation: {cell_width: 0.1, max_factors: [10, 8, 6, 4, 3, 2]}   # paper sec. III-D-3
idm:                # batched per-driver calibration (cpidlm.physics.batch_calibration)
  objective: speed
  n_design: 256
  n_starts: 3
  max_iter: 30
idm_ekf:            # the constrained IDM parameter EKF (cpidlm/drivers/personal_tracked.py)
  enabled: true     # online over each recorded (unsmoothed) first part; its estimate at the cut held
  online_reference: true  # also idm_ekf_online: the filter over the whole recording (tracking, not a prediction)
  seed: 0           # observation times
  # the filter of cpidlm/configs/ekf_recorded.yaml (ekf:): the best online closed-loop speed RMSE on
  # the training pairs' windows of its grid of observation_std x process_std
  # (results/drivers/README.md), so nothing here is tuned on the evaluated pairs
  interval: [0.1, 1.0]   # observation intervals drawn uniformly on the 0.1 s grid, s
  theta0: null           # initial estimate {v0, T, a_max, b, s0}; null: the middle of the bounds
  observation_std: 0.003 # m/s
  process_std: 0.01      # random walk per sqrt(s), share of each parameter's range
cpidlm_exported:    # the IDM parameters a trained CPIDLM emits, those of the window ending at each step
  run: null         # a run folder written by train.py (e.g. multirun/tables/cpidlm_seed0); null leaves the row out
  stride: 1         # steps between the windows whose parameters are used
pooled_prarx:
  enabled: true     # one PrARX of the training split's whole recordings, for reference
  prior_samples: 0  # > 0: also prarx_shrunk, each driver's PrARX shrunk towards the pooled by this
# hierarchical models (cpidlm/drivers/hierarchical.py): each driver's IDM and PrARX shrunk
# towards a pooled prior by a prior worth n0 samples, n0 chosen from the grid by the
# validation pairs' held-out closed-loop speed RMSE (0: the driver's own model)
hierarchical:
  enabled: true
  prarx_model: prarx   # each driver's fit: least squares shrunk towards the pooled prarx.model
  idm_grid: [0, 100, 300, 1000, 3000, 10000]
  prarx_grid: [0, 100, 1000, 10000]
# Spearman's rho of the drivers' energy factors (rest energy over the leader's), recorded
# against each model's, with a permutation p-value (cpidlm/energy/ranking.py)
ranking:
  enabled: true
  permutations: 10000

hydra:
  run:
    dir: ${paths.root}/outputs/personal/${now:%Y-%m-%d_%H-%M-%S}_${data.name}_${split}
  job:
    chdir: false
