# Fits in about one to two minutes on a 2-core laptop CPU with the synthetic default
epochs: 12
batch_size: 256
lr: 2.0e-3
weight_decay: 0.0
future: 50
train_stride: 5
eval_stride: 5
gap_weight: 0.1
grad_clip: 1.0
patience: 3
max_train_windows: 12000
max_val_windows: 4096
