"""The tla-edge contract: key expressions, payload models and their encoding (KEYSPACE.md).

Everything that publishes or reads the key space imports from here; nothing spells a key or a
payload field by hand elsewhere.
"""

from services.contract import keys
from services.contract.codec import DecodeError, decode, encode, encoding_for, schema_name
from services.contract.ids import Id, InvalidIdError, check_id
from services.contract.models import (
    MODELS_BY_NAME,
    PAYLOAD_MODELS,
    Advisory,
    CanSample,
    FixedTimePlan,
    FrictionCell,
    FrictionProfile,
    GpsSample,
    LatLon,
    MovementEvent,
    PlanPhase,
    Profile,
    Reason,
    Road,
    ServiceStats,
    SignalRef,
    SignalState,
    SpatUpdate,
    SpeedLimitSegment,
    SpeedLimitUpdate,
    SpeedLimitZone,
    Target,
    TyreSample,
)

__all__ = [
    "MODELS_BY_NAME",
    "PAYLOAD_MODELS",
    "Advisory",
    "CanSample",
    "DecodeError",
    "FixedTimePlan",
    "FrictionCell",
    "FrictionProfile",
    "GpsSample",
    "Id",
    "InvalidIdError",
    "LatLon",
    "MovementEvent",
    "PlanPhase",
    "Profile",
    "Reason",
    "Road",
    "ServiceStats",
    "SignalRef",
    "SignalState",
    "SpatUpdate",
    "SpeedLimitSegment",
    "SpeedLimitUpdate",
    "SpeedLimitZone",
    "Target",
    "TyreSample",
    "check_id",
    "decode",
    "encode",
    "encoding_for",
    "keys",
    "schema_name",
]
