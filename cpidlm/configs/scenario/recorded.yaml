# Behind a recorded leader on a straight lane (cpidlm/simulation/sumo_recorded.py): each
# run drives the followers of its data's platoons in SUMO, against the project's closed
# loop of the same platoons (the same numbers, to float32 rounding).
kind: recorded
split: test           # the split of each run's own data
max_platoons: null    # null: every platoon of the split
warmup: null          # recorded samples replayed first; null: the run's history (50)
