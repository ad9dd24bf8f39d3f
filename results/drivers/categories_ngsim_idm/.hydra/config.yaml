paths:
  root: .
  data_root: ${oc.env:CPIDLM_DATA,${paths.root}/data/raw}
  cache: ${paths.root}/data/cache
  runs: ${paths.root}/outputs/runs
  ngsim_root: ${oc.env:CPIDLM_NGSIM,${paths.root}/data/raw}
data:
  name: ngsim_i80_pairs
  history: 50
  loader:
    _target_: cpidlm.data.readers.read_pair_manifest
    path: ${paths.data_root}/ngsim-i80-pairs
    include_unlisted: false
    spacing: auto
  split:
    method: groups
    fractions:
    - 0.6
    - 0.2
    - 0.2
    seed: 0
    weight: groups
categories:
  speed_reference: traffic
  speed_limit: 29.06
  speed_margin: 0.2
  min_speed_excess: 2.0
  min_speeding_s: 2.0
  min_speeding_fraction: 0.1
  traffic_cell_m: 30.0
  traffic_cell_s: 5.0
  min_traffic_samples: 10
  accel_threshold: 1.8
  decel_threshold: 2.0
  min_event_s: 0.3
  station_margin_m: 10.0
  time_margin_s: 10.0
  same_period: true
  min_unique_events: 1
threads: 1
arx:
  inputs:
  - gap
  - dv
  - v
  delay: 0
  bias: true
  ridge: 0.0001
  p_grid:
  - 1
  - 2
  - 3
  - 4
  - 6
  - 8
  q_grid:
  - 0
  - 1
  - 2
  - 4
  fit_fraction: 0.7
  metric: rmse
  benchmark: medoid
closed_loop:
  enabled: true
  warmup: 50
clustering:
  features: idm
  k: 4
  n_init: 20
  seed: 0
  idm:
    objective: speed
    n_design: 256
    n_starts: 3
    max_iter: 30
example_driver: null
