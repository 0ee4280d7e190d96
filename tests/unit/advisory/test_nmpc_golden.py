"""Golden trajectory: one horizon of the optimal MTLA against a stored solution.

The case: the front 60 m before a light that is red for 10 more seconds, at 45 km/h, with a
reference (UAM to 50 km/h at 0.5 m/s², then constant) that would run it; the optimal profile
must brake, smoothly, to stay before the line. `golden/nmpc_red_60m.json` holds s, v, a (61
nodes) and j (60 intervals); the tolerances cover solver round-off (tol 1e-4), not a change of
formulation. To regenerate after a deliberate change: ``TLA_REGEN_GOLDEN=1 pytest <this file>``
and review the diff.
"""

import json
import os
from pathlib import Path

import numpy as np

from services.advisory.nmpc import NmpcAdvisor, NmpcParams, NmpcResult
from services.common.signal_timing import signal_state_from_plan
from services.contract import FixedTimePlan, PlanPhase
from services.contract.scenario import KMH

GOLDEN = Path(__file__).parent / "golden" / "nmpc_red_60m.json"
TOL = {"s": 5e-3, "v": 5e-3, "a": 5e-3, "j": 2e-2}
"""absolute tolerances: m, m/s, m/s², m/s³"""


def solve_case() -> NmpcResult:
    plan = FixedTimePlan(
        cycle_s=40.0,
        offset_s=-30.0,
        phases=[PlanPhase(state="green", duration_s=30.0), PlanPhase(state="red", duration_s=10.0)],
    )  # at t = 0: red until 10 s
    sig = signal_state_from_plan("TL1", "corridor", 160.0, plan, 0.0)
    t = 0.1 * np.arange(61)
    v0, v_top = 45 * KMH, 50 * KMH
    v_ref = np.minimum(v0 + 0.5 * t, v_top)
    a_ref = np.where(v_ref < v_top, 0.5, 0.0)
    advisor = NmpcAdvisor(NmpcParams(deadline_ms=1e4))
    return advisor.advise(
        "golden",
        mtla=None,
        signals=[sig],
        s_m=100.0,
        v_mps=v0,
        a_mps2=0.0,
        t_s=0.0,
        v_ref=v_ref,
        a_ref=a_ref,
    )


def test_one_horizon_matches_the_golden_trajectory() -> None:
    res = solve_case()
    assert res.success, res.failure
    got = {"s": res.s, "v": res.v, "a": res.a, "j": res.j}
    if os.environ.get("TLA_REGEN_GOLDEN") == "1":
        GOLDEN.write_text(
            json.dumps({k: [round(float(x), 6) for x in v] for k, v in got.items()}, indent=1)
        )
    golden = json.loads(GOLDEN.read_text())
    for key, tol in TOL.items():
        ref = np.asarray(golden[key])
        assert ref.shape == got[key].shape, key
        err = float(np.max(np.abs(got[key] - ref)))
        assert err <= tol, f"{key}: max deviation {err:.3g} > {tol}"
    # what the case is about: it brakes and stays before the line
    assert res.s[-1] <= 160.0 and res.a[1] < 0.0 and res.warning == "red"
