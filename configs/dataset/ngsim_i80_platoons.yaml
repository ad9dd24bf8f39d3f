# the data config ngsim_i80_platoons as the dataset to evaluate on: dataset=ngsim_i80_platoons dataset.<key>=<value>
defaults:
  - /quality@quality: default
  - /data/ngsim_i80_platoons@_here_
  - _self_
