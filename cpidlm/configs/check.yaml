# python -m cpidlm.data.check target=<file or folder> [fix=<OUT>] [data.<key>=<value> ...]
# python -m cpidlm.data.check data=<data config name> [data.<key>=<value> ...]
# The data doctor (cpidlm/data/check.py): every problem of a data set at once, each with
# the override that repairs it, then the overrides that make it load (checked by loading
# it with them). Every data.<key>=<value> (and data=<name>) is a reader override the data
# is read with, as train.py and evaluate.py take it. Exit status: 0 when the data loads as
# given, 1 when problems were found, 2 for an error of the command.
defaults:
  - override hydra/job_logging: stdout
  - _self_

target: null    # a file or folder of any supported layout (or give data=<name> instead)
fix: null       # write the repaired data here (interchange format, .csv or .parquet)

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
