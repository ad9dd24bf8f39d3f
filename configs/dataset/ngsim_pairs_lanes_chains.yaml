# the data config ngsim_pairs_lanes_chains as the dataset to evaluate on: dataset=ngsim_pairs_lanes_chains dataset.<key>=<value>
defaults:
  - /quality@quality: default
  - /data/ngsim_pairs_lanes_chains@_here_
  - _self_
