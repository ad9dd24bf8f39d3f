# The ring road of Sugiyama et al. (2008), New J. Phys. 10 033001: 22 cars on a 230 m
# circuit (cpidlm/simulation/sumo_ring.py); the cars start at rest, uniformly spaced with
# small random offsets, on SUMO's IDM until they have the runs' history, then online.
kind: ring
vehicles: 22
circumference: 230.0  # m
length: 4.5           # m, each car
perturbation: 0.5     # m, standard deviation of the offsets from uniform spacing
initial_speed: 0.0    # m/s
speed_limit: 30.0     # m/s, the road's (above every learned desired speed)
duration: 300.0       # s
seeds: [0, 1, 2]      # of the offsets, one ring run per seed and model
threshold: 1.0        # m/s: speeds this far apart (std across cars) make a wave
