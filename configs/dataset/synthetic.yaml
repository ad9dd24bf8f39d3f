# the data config synthetic as the dataset to evaluate on: dataset=synthetic dataset.<key>=<value>
defaults:
  - /quality@quality: default
  - /data/synthetic@_here_
  - _self_
