# PrARX with input delay (Wilhelem et al. 2017, eq. 1-4): three softmax-weighted ARX modes
# on (acceleration, range, range rate, adjusted inverse headway) delayed by 0.3 s;
# identified on the training split in setup (no gradient training)
name: prarx
net:
  _target_: cpidlm.models.prarx.PrARXPredictor
  n_modes: 3
  delay_s: 0.3
  p: 1                      # acceleration lags from the delay on (eq. 4: one)
  q: 0                      # input order: q + 1 lags of each input (eq. 4: one)
  inputs: [gap, dv, inv_headway]
  bias: true
  mode_bounds: [[null, -0.35], [-0.45, 0.45], [0.35, null]]   # Table II, m/s^2
  theta_method: cluster     # cluster: least squares per mode; joint: on the mixed output
  ridge: 1.0e-4
  logistic_l2: 1.0e-3
  accel_bounds: [-9.0, 5.0] # m/s^2, output clamp
  # learning-data decimation by acceleration cells (sec. III-D-3); null: every sample,
  # e.g. {cell_width: 0.1, max_factors: [10, 8, 6, 4, 3, 2]}
  decimation: null
  # refine on the closed-loop simulation error after the least squares (model=prarx_se);
  # null: least squares only, as the paper identifies it
  refine: null
