# the data config ngsim_i80_official as the dataset to evaluate on: dataset=ngsim_i80_official dataset.<key>=<value>
defaults:
  - /quality@quality: default
  - /data/ngsim_i80_official@_here_
  - _self_
