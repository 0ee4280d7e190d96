"""The capacity search of `tla bench e2e` (doubling, halving, bisection), on a fake bench whose
service is served up to a known fleet size."""

from typing import Any

from hypothesis import given
from hypothesis import strategies as st

from services.advisory.bench_e2e import percentile, search


class FakeBench:
    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self.calls: list[int] = []

    def level(self, mode: str, names: list[str], n: int) -> dict[str, Any]:
        self.calls.append(n)
        return {"vehicles": n, "served": n <= self.capacity}


@given(capacity=st.integers(0, 20_000), start=st.integers(1, 2_000))
def test_search_brackets_the_capacity_within_10_percent(capacity: int, start: int) -> None:
    bench = FakeBench(capacity)
    result = search(bench, "mtla", [], start, limit=16_000)  # type: ignore[arg-type]
    lo, hi = result["max_served"], result["first_failed"]
    assert lo <= capacity
    if hi is None:
        assert lo >= 8_000 and result["capped_at"] == 16_000
    else:
        assert capacity < hi
        assert lo == 0 or hi - lo <= max(1, lo // 10)
    assert [t["vehicles"] for t in result["trail"]] == bench.calls
    assert len(bench.calls) <= 30


def test_percentile_nearest_rank() -> None:
    values = [float(v) for v in range(1, 101)]
    assert percentile(values, 0.5) == 50.0
    assert percentile(values, 0.99) == 99.0
    assert percentile(values, 1.0) == 100.0
    assert percentile([], 0.5) is None
    assert percentile([7.0], 0.99) == 7.0
