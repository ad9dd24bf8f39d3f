# python evaluate.py [run=<run folder>|latest] [eval.setting=pair|platoon] [data=<data config>]
defaults:
  - paths: default
  - eval: default
  - override hydra/job_logging: stdout   # log to the terminal; evaluation writes no run folder
  - _self_

run: latest
threads: 1   # torch CPU threads (0: torch's default)
# evaluate on another dataset than the run was trained on: a data config name (e.g.
# ngsim_i80_platoons, whose split is then used), or null for the run's own data and split
data: null

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
