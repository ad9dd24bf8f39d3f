# python -m cpidlm.drivers.personal [data=<data config>] [split=test|all|train|val]
# Personalised driver models and energy (Wilhelem et al. 2017): each pair's first part
# identifies the driver's PrARX and calibrates its IDM, the rest is simulated behind the
# recorded leader, and the road-load energy of the simulated and recorded rests compared.
defaults:
  - paths: default
  - data: ngsim_i80_pairs
  - road_load@vehicle: passenger_car   # configs/road_load/: the vehicle of the road-load model
  - _self_

threads: 1
split: test
fit_fraction: 0.6   # share of each recording that identifies; the rest is simulated
history: 50         # P, steps a window model reads (the cut is at least this far in)
horizon: 50         # steps per forward pass of the closed-loop simulation

# profiles smoothed before everything (cpidlm.data.smoothing): kalman | savgol | none
smoothing: {method: kalman, position_noise: 0.5, jerk_noise: 1.0}

prarx:
  model: prarx      # configs/model/<model>.yaml, with these net settings on top
  net:
    decimation: {cell_width: 0.1, max_factors: [10, 8, 6, 4, 3, 2]}   # paper sec. III-D-3
idm:                # batched per-driver calibration (cpidlm.physics.batch_calibration)
  objective: speed
  n_design: 256
  n_starts: 3
  max_iter: 30
pooled_prarx:
  enabled: true     # one PrARX of the training split's whole recordings, for reference
  prior_samples: 300  # > 0: also prarx_shrunk, each driver's PrARX shrunk towards the pooled

hydra:
  run:
    dir: ${paths.root}/outputs/personal/${now:%Y-%m-%d_%H-%M-%S}_${data.name}_${split}
  job:
    chdir: false
