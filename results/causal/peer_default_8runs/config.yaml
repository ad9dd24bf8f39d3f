paths:
  root: .
  data_root: ../shared/data
  cache: ./data/cache
  runs: ./outputs/runs
  ngsim_root: ./data/raw
data:
  name: ngsim_i80_platoons
  history: 50
  loader:
    _target_: cpidlm.data.readers.read_wide_platoons
    path: ../shared/data/ngsim-i80-platoons
    vehicle_length: 4.5
    negative_gaps: trim
    min_steps: 100
  quality:
    repeated_ids: same_vehicle
  split:
    method: file
    fractions: null
    seed: 0
    weight: steps
    path: data/splits/ngsim-i80-platoons-peer.json
    val_fraction: 0.2
causal:
  name: sam
  nruns: 8
  seed: 0
  n_samples: 20000
  batch_size: 256
  train_steps: 3000
  average_steps: 1000
  lr_generator: 0.01
  lr_discriminator: 0.001
  lr_gates: 0.01
  gate_optimizer: adam
  gate_warmup: 0.3
  orientation: pairwise
  generator_hidden: 20
  generator_layers: 2
  generator_activation: tanh
  noise_dim: 1
  generator_noise: joint
  noise_hidden: 8
  objective: residual
  reconstruction: nll
  residual_components: 5
  lambda_dependence: 1.0
  discriminator: per_variable
  discriminator_hidden: 64
  discriminator_layers: 2
  lambda_sparsity: 0.03
  dag_penalty: expm
  dag_start: 0.3
  dag_increase: 0.01
  gate_estimator: score
  score_loss_clip: 5.0
  instance_noise: 0.05
  gate_temperature: 1.0
  gate_init: 2.0
  threshold: 0.5
  standardise: true
  num_threads: 1
  workers: 1
  samples:
    exact_relation: implied
    a_sink: true
    response_lag: 0.0
out_root: ./outputs/causal
out_dir: results/causal/peer_default_8runs
cache: true
force: false
train:
  epochs: 20
  batch_size: 256
  lr: 0.002
  future: 20
  train_stride: 1
  eval_stride: 5
  max_train_windows: 0
  max_val_windows: 0
  patience: 3
  gap_weight: 1.0
  grad_clip: 1.0
  objective:
    horizons:
    - 1
    - 5
    - 10
    - 20
