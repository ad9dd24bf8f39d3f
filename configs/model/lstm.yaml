# Data-driven LSTM baseline: accelerations step by step through the shared integrator
name: lstm
net:
  _target_: cpidlm.models.lstm.LSTMPredictor
  hidden: 64
  layers: 1
  max_accel: 5.0
