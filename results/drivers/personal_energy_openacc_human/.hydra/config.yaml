paths:
  root: .
  data_root: ${oc.env:CPIDLM_DATA,${paths.root}/data/raw}
  cache: ${paths.root}/data/cache
  runs: ${paths.root}/outputs/runs
  ngsim_root: ${oc.env:CPIDLM_NGSIM,${paths.root}/data/raw}
data:
  name: openacc_human
  history: 50
  loader:
    _target_: cpidlm.data.readers.read_pair_manifest
    path: ${paths.data_root}/openacc-astazero
    assemble_platoons: true
    spacing: net
    select:
      acc_engaged: false
  split:
    method: time
    fractions:
    - 0.6
    - 0.2
    - 0.2
vehicle:
  mass_kg: 1500.0
  rotating_mass_kg: 40.0
  rolling_resistance: 0.01
  drag_coefficient: 0.3
  frontal_area_m2: 2.2
  air_density: 1.2041
  gravity: 9.80665
  slope_rad: 0.0
  drivetrain_efficiency: 0.9
  regenerative_braking: false
  regen_efficiency: 0.6
  auxiliary_power_w: 0.0
threads: 1
split: all
fit_fraction: 0.6
history: 50
horizon: 50
smoothing:
  method: kalman
  position_noise: 0.5
  jerk_noise: 1.0
prarx:
  model: prarx
  net:
    decimation:
      cell_width: 0.1
      max_factors:
      - 10
      - 8
      - 6
      - 4
      - 3
      - 2
idm:
  objective: speed
  n_design: 256
  n_starts: 3
  max_iter: 30
pooled_prarx:
  enabled: true
  prior_samples: 300
