"""Random signalized corridors for property tests and sweeps (a seeded generator).

`random_corridor(seed)` draws a valid `Scenario` (the same one for the same seed):
- 2-6 fixed-time lights, the first 80-400 m from the start, then every 150-500 m (so the next
  light is always within the MTLA's 500 m horizon once the previous one is passed), the road
  ending 80-300 m after the last one;
- cycles of 60-120 s (whole seconds), a green of 35-60 % of it, a yellow of 0, 3 or 4 s, red
  for the rest, the phase list rotated so that some plans start on red or yellow, any offset;
- a speed limit of 30-70 km/h (multiple of 5), a minimum speed of 0 or 10-20 km/h;
- 0-2 low-friction patches of 40-300 m with μ 0.3-0.8 on dry asphalt (0.9);
- one vehicle entering at 0-30 m at 0-120 s, at 0 (one time in ten) or 40-100 % of the limit;
- a duration long enough to drive the road at a third of the limit and wait at every light.
"""

import numpy as np

from services.contract.scenario import Scenario, parse_scenario


def random_corridor_data(seed: int) -> dict[str, object]:
    """The JSON data of the random corridor `seed` (see the module docstring)."""
    rng = np.random.default_rng([seed, 0x7A1])
    n = int(rng.integers(2, 7))
    positions = [float(rng.uniform(80.0, 400.0))]
    for _ in range(n - 1):
        positions.append(positions[-1] + float(rng.uniform(150.0, 500.0)))
    length = positions[-1] + float(rng.uniform(80.0, 300.0))
    signals = []
    for k, s in enumerate(positions):
        cycle = float(rng.integers(60, 121))
        green = round(float(rng.uniform(0.35, 0.60)) * cycle, 1)
        yellow = float(rng.choice([0.0, 3.0, 4.0]))
        red = round(cycle - green - yellow, 6)
        phases = [{"state": "green", "duration_s": green}]
        if yellow > 0.0:
            phases.append({"state": "yellow", "duration_s": yellow})
        phases.append({"state": "red", "duration_s": red})
        rot = int(rng.integers(0, len(phases)))
        phases = phases[rot:] + phases[:rot]
        signals.append(
            {
                "id": f"L{k + 1}",
                "s_m": round(s, 2),
                "cycle_s": cycle,
                "offset_s": round(float(rng.uniform(0.0, cycle)), 2),
                "phases": phases,
            }
        )
    limit = float(rng.choice([30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0, 65.0, 70.0]))
    min_speed = 0.0 if rng.random() < 0.3 else float(rng.uniform(10.0, 20.0))
    friction = [{"from_m": 0.0, "to_m": round(length, 2), "mu": 0.9}]
    for _ in range(int(rng.integers(0, 3))):
        a = float(rng.uniform(0.0, length - 40.0))
        b = min(a + float(rng.uniform(40.0, 300.0)), length)
        friction.append(
            {
                "from_m": round(a, 2),
                "to_m": round(b, 2),
                "mu": round(float(rng.uniform(0.3, 0.8)), 2),
            }
        )
    v0 = 0.0 if rng.random() < 0.1 else float(rng.uniform(0.4, 1.0)) * limit
    start_time = round(float(rng.uniform(0.0, 120.0)), 1)
    max_cycle = max(float(sig["cycle_s"]) for sig in signals)  # type: ignore[arg-type]
    duration = start_time + length / (limit / 3.6 / 3.0) + n * max_cycle + 60.0
    return {
        "name": f"random-corridor-{seed}",
        "description": f"random corridor {seed}: {n} lights over {length:.0f} m",
        "origin": {"lat": 45.0 + 0.01 * (seed % 50), "lon": 9.0 + 0.01 * (seed % 37)},
        "road": {
            "id": "road",
            "length_m": round(length, 2),
            "heading_deg": round(float(rng.uniform(0.0, 360.0)), 1),
            "speed_limit_kmh": limit,
            "min_speed_kmh": round(min_speed, 1),
        },
        "signals": signals,
        "friction": friction,
        "vehicles": [
            {
                "id": "ego",
                "start_s_m": round(float(rng.uniform(0.0, 30.0)), 2),
                "start_time_s": start_time,
                "v0_kmh": round(v0, 2),
            }
        ],
        "duration_s": round(duration, 1),
        "network": {"latency_ms": 10.0, "loss": 0.001},
    }


def random_corridor(seed: int) -> Scenario:
    """The random corridor `seed` as a validated `Scenario`."""
    return parse_scenario(random_corridor_data(seed), f"random corridor {seed}")
