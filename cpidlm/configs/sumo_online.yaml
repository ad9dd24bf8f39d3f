# python -m cpidlm.simulation.sumo_online [scenario=ring|recorded] [run=<run folder>|latest]
#                                         [runs=[<run>,<glob>,...]] [runs_dir=<folder>]
# Trained runs driving SUMO vehicles online, one batched forward pass per step
# (cpidlm/simulation/sumo_online.py, cpidlm/simulation/sumo_command.py): behind a recorded
# leader against the project's closed loop (scenario=recorded), or on the ring road of
# Sugiyama et al. (2008) with the references beside them (scenario=ring).
defaults:
  - paths: default
  - scenario: ring
  - override hydra/job_logging: stdout
  - _self_

# which runs, as evaluate.py chooses them: one run folder (or latest), a list of run
# folders / globs / folders holding runs, or every finished run below runs_dir
run: latest
runs: null
runs_dir: null
threads: 1          # torch CPU threads (0: torch's default)
backend: libsumo    # libsumo (SUMO in the process, fast) or traci (a socket)
# steps between encodings of the histories: each plan is stepped on the states that
# happen (cpidlm/simulation/online.py); 1 re-encodes every step
replan: 10
# SUMO speed mode of driven vehicles: 0, the model's speed as is (SUMO's own safety checks
# off, collisions counted); 31, SUMO caps it at its safe speed and acceleration bounds
speed_mode: 0
# the ring's references: idm_calibrated (the IDM calibrated on the runs' training split,
# driven online), exported (the static vTypes of each export in `exported`, driven by
# SUMO), krauss (SUMO's default model)
references: [idm_calibrated, exported, krauss]
exported: []        # exports (their folders or drivers.rou.xml) for the exported rows
out_dir: null       # default <runs folder>/sumo_online/<scenario kind>

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
