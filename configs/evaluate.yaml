# python evaluate.py [run=<run folder>|latest] [runs=[<run>,<glob>,...]] [runs_dir=<folder>]
#                    [eval.setting=pair|platoon|platoon-predicted-leader|pair-predicted-leader]
#                    [eval.leader_model=constant_acceleration|constant_speed|<leader run folder>]
#                    [eval.regime=...] [dataset=<data config>]
defaults:
  - paths: default
  - eval: default
  - override hydra/job_logging: stdout   # log to the terminal; evaluation writes no run folder
  - _self_

run: latest
# several runs on the same windows, one row per model name (mean ± std over seeds):
# a list of run folders, globs, or folders holding runs (e.g. runs=[outputs/runs/*_lstm])
runs: null
# every run folder below this folder, e.g. a Hydra multirun folder (multirun/<date>)
runs_dir: null
threads: 1   # torch CPU threads (0: torch's default)
# evaluate on another dataset than the run was trained on: a data config name (e.g.
# ngsim_i80_platoons, whose split is then used), or null for the run's own data and split
dataset: null

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
