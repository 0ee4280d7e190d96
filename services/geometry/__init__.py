"""Geometry core: WGS84 <-> local ENU, roads as paths with abscissa s, and map matching.

Used by the active map (tyre reports), the advisory service (the paper's "Localization"
block: GPS fix -> abscissa s) and the simulator (abscissa s -> GPS fix).
"""

from services.geometry.matching import MapMatch, MapMatcher, MatchLimits
from services.geometry.road import RoadGeometry, road_from_scenario

__all__ = ["MapMatch", "MapMatcher", "MatchLimits", "RoadGeometry", "road_from_scenario"]
