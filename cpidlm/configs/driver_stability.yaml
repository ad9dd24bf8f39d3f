# python -m cpidlm.simulation.driver_stability exports={<label>: [<export>, ...]}
#                                               [speeds=[...]] [out_dir=...]
# Linear string stability of the IDM at every exported driver's median parameters and each
# equilibrium speed (cpidlm/physics/string_stability.py): the share of string-unstable
# drivers per label and speed, and a figure. An export is a run folder holding one
# `python export.py` export, its folder, or its summary.csv; a label's exports are e.g. its
# training seeds (mean +- std over them).
defaults:
  - paths: default
  - override hydra/job_logging: stdout
  - _self_

exports: null        # {label: [export, ...]}
speeds: [1.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0]   # m/s, equilibrium speeds
out_dir: outputs/driver_stability

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
