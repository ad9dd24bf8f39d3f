# the data config interchange as the dataset to evaluate on: dataset=interchange dataset.<key>=<value>
defaults:
  - /quality@quality: default
  - /data/interchange@_here_
  - _self_
