# the data config ngsim_i80_pairs_lanes as the dataset to evaluate on: dataset=ngsim_i80_pairs_lanes dataset.<key>=<value>
defaults:
  - /quality@quality: default
  - /data/ngsim_i80_pairs_lanes@_here_
  - _self_
