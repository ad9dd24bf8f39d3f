# the data config ngsim_i80_pairs as the dataset to evaluate on: dataset=ngsim_i80_pairs dataset.<key>=<value>
defaults:
  - /quality@quality: default
  - /data/ngsim_i80_pairs@_here_
  - _self_
