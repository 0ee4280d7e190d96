"""The site clock as seen by the HMI: offset between the messages' site time and local time.

Messages carry site time (UNIX s, or simulated s under simulation). The HMI estimates
``offset = site time of the latest message - local time it was received`` and shows
``site now = local now + offset``, so countdowns and the diagram's "now" follow a simulated
clock too. Choice: only messages stamped when they are sent count as "strong" observations
(vehicle GPS, CAN, advisories); a `SignalState` may be republished long after its SPaT
timestamp (e.g. when it turns stale), so signals are "weak" observations, used only while no
strong one has been seen. Before any observation the offset is 0 (site time = local time).
"""


class SiteClock:
    """Offset estimator; all times in s."""

    def __init__(self) -> None:
        self._offset = 0.0
        self._strong_seen = False
        self.observations = 0

    def observe(self, site_t: float, local_t: float, *, strong: bool = True) -> None:
        """A message stamped `site_t` was received at local time `local_t`."""
        if not strong and self._strong_seen:
            return
        self._strong_seen = self._strong_seen or strong
        self._offset = site_t - local_t
        self.observations += 1

    @property
    def offset_s(self) -> float:
        """Site time minus local time, s."""
        return self._offset

    def now(self, local_now: float) -> float:
        """Site time at local time `local_now`, s."""
        return local_now + self._offset
