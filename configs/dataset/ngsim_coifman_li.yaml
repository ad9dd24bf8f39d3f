# the data config ngsim_coifman_li as the dataset to evaluate on: dataset=ngsim_coifman_li dataset.<key>=<value>
defaults:
  - /quality@quality: default
  - /data/ngsim_coifman_li@_here_
  - _self_
