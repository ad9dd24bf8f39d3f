# the data config openacc_astazero as the dataset to evaluate on: dataset=openacc_astazero dataset.<key>=<value>
defaults:
  - /quality@quality: default
  - /data/openacc_astazero@_here_
  - _self_
