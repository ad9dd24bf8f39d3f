# the data config openacc_human as the dataset to evaluate on: dataset=openacc_human dataset.<key>=<value>
defaults:
  - /quality@quality: default
  - /data/openacc_human@_here_
  - _self_
