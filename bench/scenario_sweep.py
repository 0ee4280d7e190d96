"""The big random-corridor sweep of the simulator (same as `tla bench sweep`).

python bench/scenario_sweep.py --seeds 0:1000 [--gps-noise 3 --latency-ms 100 --loss 0.1]
"""

from simulator.bench import sweep

if __name__ == "__main__":
    sweep()
