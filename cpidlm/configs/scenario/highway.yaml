# A 3-lane highway with an on-ramp (cpidlm/simulation/sumo_highway.py): 800 m upstream,
# a 250 m merge section (the ramp's acceleration lane ends), 700 m downstream; random
# flows on the main road and the ramp; SUMO's LC2013 changes lanes, the runs follow cars.
kind: highway
main_flow: 4800.0     # veh/h over the main road's 3 lanes
ramp_flow: 900.0      # veh/h
speed_limit: 25.0     # m/s, main road (the ramp 2/3 of it)
duration: 420.0       # s
warmup: 120.0         # s left out of the measures
seeds: [0]            # of the random flows, one run per seed and model
