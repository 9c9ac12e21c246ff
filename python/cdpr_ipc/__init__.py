"""cdpr_ipc: the Python side of cdpr-rig's IPC contract (docs/ipc.md) over PyPI iceoryx2."""

from .samples import (  # noqa: F401
    GAINS_ACCEPTED,
    GAINS_REFUSED,
    STATE_BRAKED,
    STATE_END,
    TENSION_NO_COMMAND,
    TENSION_OK,
    DisturbanceSample,
    FaultSlot,
    GainsReplySample,
    GainsSample,
    StateSample,
    StopSample,
    TensionSample,
)
from .services import IpcError, Observer, PlantSide, service_name  # noqa: F401

__version__ = "0.1.0"
