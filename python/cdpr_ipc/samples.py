"""The sample layouts of the rig's IPC contract (docs/ipc.md), as ctypes Structures.

Each type carries the exact Rust type name iceoryx2 checks (``type_name()``: PyPI iceoryx2's
``get_type_name`` uses it when a type has one), its size and its alignment (8). The user header
is left at iceoryx2-python's default, which is the Rust side's ``()``: type name ``"()"``,
size 0, alignment 1. Never call ``set_user_header`` on these services.

All fields are u64, f64 or bytes (``[f64; n]`` is ``c_double * n``, ``[u8; n]`` is
``c_uint8 * n``): no padding anywhere.
"""

import ctypes

c_u64 = ctypes.c_uint64
c_f64 = ctypes.c_double
c_u8 = ctypes.c_uint8

#: ``StateSample.flags``: the run has ended, no more ticks follow.
STATE_END = 1
#: ``StateSample.flags``: the plant is in its safe state (winch brakes on).
STATE_BRAKED = 2
#: ``TensionSample.status``: the tensions are valid.
TENSION_OK = 0
#: ``TensionSample.status``: no command could be computed: do not apply.
TENSION_NO_COMMAND = 1

#: ``GainsReplySample.status``: the gains were taken (in use after the next commanded tick).
GAINS_ACCEPTED = 0
#: ``GainsReplySample.status``: the gains were refused; ``reason`` says why.
GAINS_REFUSED = 1

#: Fault slots in a DisturbanceSample.
FAULT_SLOTS = 16
#: ``FaultSlot.kind`` codes: 1 + the index of a kind's name here (0: an unused slot).
FAULT_KINDS = (
    "sinusoid", "step", "impulse", "payload", "noise", "bias",
    "stuck", "nan", "drop", "delay", "slack", "limit",
)
DISTURBANCE_NONE = 0
DISTURBANCE_SINUSOID = 1


class _Sample(ctypes.Structure):
    """Common helpers; subclasses set ``_type_name`` and ``_fields_``."""

    _type_name = ""

    @classmethod
    def type_name(cls) -> str:
        """The Rust type name iceoryx2 compares (``#[type_name(...)]`` on the Rust type)."""
        return cls._type_name

    def to_dict(self) -> dict:
        """Fields as plain Python values (arrays as lists), e.g. for JSON."""
        out = {}
        for name, _ in self._fields_:
            v = getattr(self, name)
            if isinstance(v, ctypes.Array):
                v = [x.to_dict() if isinstance(x, _Sample) else x for x in v]
            elif isinstance(v, _Sample):
                v = v.to_dict()
            out[name] = v
        return out

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.to_dict()})"


class StateSample(_Sample):
    """Plant to controller, once per tick."""

    _type_name = "cdpr::StateSample.v1"
    _fields_ = [
        ("tick", c_u64),
        ("scheduled_ns", c_u64),
        ("sent_ns", c_u64),
        ("flags", c_u64),
        ("t_s", c_f64),
        ("period_s", c_f64),
        ("position_m", c_f64 * 3),
        ("velocity_m_s", c_f64 * 3),
        ("cable_lengths_m", c_f64 * 4),
        ("cable_rates_m_s", c_f64 * 4),
    ]


class TensionSample(_Sample):
    """Controller to plant, once per state sample (v3: with the controller's state estimate)."""

    _type_name = "cdpr::TensionSample.v3"
    _fields_ = [
        ("tick", c_u64),
        ("state_sent_ns", c_u64),
        ("received_ns", c_u64),
        ("sent_ns", c_u64),
        ("gains_version", c_u64),
        ("status", c_u64),
        ("states_missed", c_u64),
        ("tensions_n", c_f64 * 4),
        ("force_n", c_f64 * 3),
        ("force_error_n", c_f64),
        ("estimated_position_m", c_f64 * 3),
        ("estimated_velocity_m_s", c_f64 * 3),
    ]


class FaultSlot(_Sample):
    """One fault of DisturbanceSample.faults."""

    _type_name = "cdpr::FaultSlot.v1"
    _fields_ = [
        ("kind", c_u64),
        ("start_s", c_f64),
        ("duration_s", c_f64),
        ("params", c_f64 * 4),
    ]


class DisturbanceSample(_Sample):
    """disturbance-proc to plant: the external force and the fault schedule."""

    _type_name = "cdpr::DisturbanceSample.v2"
    _fields_ = [
        ("seq", c_u64),
        ("kind", c_u64),
        ("amplitude_n", c_f64 * 3),
        ("omega_rad_s", c_f64),
        ("start_s", c_f64),
        ("fault_seed", c_u64),
        ("fault_count", c_u64),
        ("faults", FaultSlot * FAULT_SLOTS),
    ]


class GainsSample(_Sample):
    """tuner-proc to controller: new gains (version non-zero, new per push)."""

    _type_name = "cdpr::GainsSample.v1"
    _fields_ = [
        ("version", c_u64),
        ("kp", c_f64 * 3),
        ("ki", c_f64 * 3),
        ("kd", c_f64 * 3),
        ("ko", c_f64 * 3),
        ("c", c_f64 * 3),
        ("ks", c_f64 * 3),
    ]


class GainsReplySample(_Sample):
    """Controller to pushers: each gains push accepted or refused, and why."""

    _type_name = "cdpr::GainsReplySample.v1"
    _fields_ = [
        ("version", c_u64),
        ("status", c_u64),
        ("reason", c_u8 * 240),
    ]

    def reason_text(self) -> str:
        """The reason, UTF-8 up to its first NUL byte."""
        raw = bytes(self.reason)
        return raw.split(b"\0", 1)[0].decode("utf-8", errors="replace")


class StopSample(_Sample):
    """Any process to all: stop the run."""

    _type_name = "cdpr::StopSample.v1"
    _fields_ = [("pid", c_u64)]


#: Every sample type, by its Rust struct name.
ALL = {
    t.__name__: t
    for t in (
        StateSample, TensionSample, DisturbanceSample, FaultSlot, GainsSample, GainsReplySample,
        StopSample,
    )
}
