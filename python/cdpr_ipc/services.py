"""Nodes and services of a rig, opened with exactly the contract's settings (docs/ipc.md,
shared/ipc/src/services.rs): iceoryx2 refuses an open whose settings differ.

Every service of rig ``<rig>`` is ``cdpr/<rig>/<topic>``. ``PlantSide`` is what a bridge to real
winch drives needs; ``Observer`` only subscribes and can never command.
"""

import ctypes
import math
import os
import time

import iceoryx2 as iox2

from .samples import (
    DisturbanceSample,
    GainsReplySample,
    GainsSample,
    StateSample,
    StopSample,
    TensionSample,
)

SERVICE_TYPE = iox2.ServiceType.Ipc

#: topic -> (payload type, max publishers, subscriber buffer, history)
TOPICS = {
    "state": (StateSample, 1, 64, 0),
    "tension": (TensionSample, 1, 64, 0),
    "disturbance": (DisturbanceSample, 4, 4, 1),
    "gains": (GainsSample, 4, 4, 1),
    "gains_reply": (GainsReplySample, 1, 8, 0),
    "stop": (StopSample, 4, 4, 0),
}
MAX_SUBSCRIBERS = 8
MAX_NODES = 16
EVENT_MAX_NOTIFIERS = 4
EVENT_MAX_LISTENERS = 8


class IpcError(RuntimeError):
    """An iceoryx2 call failed; the message names what and which service."""


def service_name(rig: str, topic: str) -> str:
    """``cdpr/<rig>/<topic>``."""
    if topic not in TOPICS:
        raise ValueError(f"unknown topic {topic!r} (one of {', '.join(TOPICS)})")
    return f"cdpr/{rig}/{topic}"


def node(name: str):
    """A node like the Rust side's: default iceoryx2 config (not a config file), no signal
    handling of its own, log level Error unless IOX2_LOG_LEVEL says otherwise. Creating a node
    removes dead nodes' resources (iceoryx2's default)."""
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    try:
        return (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(name))
            .config(iox2.config.default())
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(SERVICE_TYPE)
        )
    except Exception as e:  # iceoryx2 raises its own exception types
        raise IpcError(f"cannot create the iceoryx2 node {name!r}: {e!r}") from e


def pubsub(node_, rig: str, topic: str):
    """The publish-subscribe service of ``topic``, opened or created with the rig's settings."""
    payload, max_publishers, buffer, history = TOPICS[topic]
    name = service_name(rig, topic)
    try:
        return (
            node_.service_builder(iox2.ServiceName.new(name))
            .publish_subscribe(payload)
            .max_publishers(max_publishers)
            .max_subscribers(MAX_SUBSCRIBERS)
            .max_nodes(MAX_NODES)
            .subscriber_max_buffer_size(buffer)
            .history_size(history)
            .enable_safe_overflow(True)
            .open_or_create()
        )
    except Exception as e:
        raise IpcError(f"cannot open service {name}: {e!r}") from e


def event(node_, rig: str, topic: str):
    """The event service paired with ``topic`` (same name)."""
    name = service_name(rig, topic)
    try:
        return (
            node_.service_builder(iox2.ServiceName.new(name))
            .event()
            .max_notifiers(EVENT_MAX_NOTIFIERS)
            .max_listeners(EVENT_MAX_LISTENERS)
            .max_nodes(MAX_NODES)
            .open_or_create()
        )
    except Exception as e:
        raise IpcError(f"cannot open event service {name}: {e!r}") from e


_HOLDERS = {
    "state": "a plant (plant-proc or a bridge to the drives)",
    "tension": "a controller (controller-proc)",
}


def publisher(service, rig: str, topic: str):
    """A publisher that never blocks (DiscardData: a slow reader loses its oldest sample)."""
    try:
        return (
            service.publisher_builder()
            .backpressure_strategy(iox2.BackpressureStrategy.DiscardData)
            .create()
        )
    except Exception as e:
        if topic in _HOLDERS and "ExceedsMaxSupportedPublishers" in repr(e):
            raise IpcError(
                f"rig {rig!r} already has {_HOLDERS[topic]} publishing on "
                f"{service_name(rig, topic)} (one per rig)"
            ) from e
        raise IpcError(f"cannot create a publisher on {service_name(rig, topic)}: {e!r}") from e


def subscriber(service, rig: str, topic: str):
    """A subscriber with the topic's buffer (and its history, for late joiners)."""
    _, _, buffer, history = TOPICS[topic]
    try:
        b = service.subscriber_builder().buffer_size(buffer)
        if history > 0:
            b = b.history_request(history)
        return b.create()
    except Exception as e:
        raise IpcError(f"cannot create a subscriber on {service_name(rig, topic)}: {e!r}") from e


def notifier(node_, rig: str, topic: str):
    try:
        return event(node_, rig, topic).notifier_builder().create()
    except IpcError:
        raise
    except Exception as e:
        raise IpcError(f"cannot create a notifier on {service_name(rig, topic)}: {e!r}") from e


def listener(node_, rig: str, topic: str):
    try:
        return event(node_, rig, topic).listener_builder().create()
    except IpcError:
        raise
    except Exception as e:
        raise IpcError(f"cannot create a listener on {service_name(rig, topic)}: {e!r}") from e


def send(publisher_, value) -> None:
    """Sends a copy of the ctypes sample ``value``."""
    publisher_.send_copy(value)


def receive(subscriber_, payload_type):
    """The next sample as an owned copy of ``payload_type`` (the shared-memory sample is
    released at once), or None when there is none."""
    sample = subscriber_.receive()
    if sample is None:
        return None
    try:
        out = payload_type()
        ctypes.memmove(ctypes.byref(out), sample.payload_ptr, ctypes.sizeof(payload_type))
        return out
    finally:
        sample.delete()


def receive_all(subscriber_, payload_type):
    """Every sample waiting, oldest first, as owned copies."""
    out = []
    while True:
        s = receive(subscriber_, payload_type)
        if s is None:
            return out
        out.append(s)


class _StopLine:
    """The stop topic: whether another process asked the rig to stop (and, for a side that may,
    asking it)."""

    def __init__(self, node_, rig: str, can_request: bool):
        service = pubsub(node_, rig, "stop")
        self._sub = subscriber(service, rig, "stop")
        self._pub = publisher(service, rig, "stop") if can_request else None

    def requested(self) -> bool:
        me = os.getpid()
        return any(s.pid != me for s in receive_all(self._sub, StopSample))

    def request(self) -> None:
        if self._pub is not None:
            try:
                send(self._pub, StopSample(pid=os.getpid()))
            except Exception:
                pass  # best effort: the peers may be gone


class PlantSide:
    """The plant's ends of a rig: state publisher + notifier, tension subscriber + listener,
    and the stop line. One per rig (``state`` admits one publisher: a second plant side is
    refused with IpcError naming the rig)."""

    def __init__(self, rig: str, node_name: str = "py-plant"):
        self.rig = rig
        self.node = node(node_name)
        self._state_service = pubsub(self.node, rig, "state")
        self._tension_service = pubsub(self.node, rig, "tension")
        self.state_pub = publisher(self._state_service, rig, "state")
        self.state_notifier = notifier(self.node, rig, "state")
        self.tension_sub = subscriber(self._tension_service, rig, "tension")
        self.tension_listener = listener(self.node, rig, "tension")
        self.stop_line = _StopLine(self.node, rig, can_request=True)

    def controller_present(self) -> bool:
        """As the Rust plant decides it: someone publishes tensions and subscribes to states.
        (An observer's state subscriber counts too: start observers after the controller.)"""
        return (
            self._tension_service.dynamic_config.number_of_publishers > 0
            and self._state_service.dynamic_config.number_of_subscribers > 0
        )

    def wait_for_controller(self, timeout_s: float = 10.0, poll_s: float = 1e-3) -> None:
        """Returns once a controller is there; raises TimeoutError naming the tension service."""
        give_up = time.monotonic() + timeout_s
        while not self.controller_present():
            if self.stop_line.requested():
                raise InterruptedError(f"rig {self.rig!r} was asked to stop before it started")
            if time.monotonic() > give_up:
                raise TimeoutError(
                    f"no controller on rig {self.rig!r} after {timeout_s:g} s "
                    f"(nobody publishes on {service_name(self.rig, 'tension')} "
                    f"and subscribes to {service_name(self.rig, 'state')})"
                )
            time.sleep(poll_s)
        self.state_pub.update_connections()

    def send_state(self, state: StateSample) -> None:
        """Sends the state sample and notifies the controller."""
        send(self.state_pub, state)
        self.state_notifier.notify()

    def receive_tensions(self):
        """Every tension sample waiting, oldest first."""
        return receive_all(self.tension_sub, TensionSample)

    def wait_for_tension(self, tick: int, timeout_s: float):
        """The tension sample answering ``tick``, waiting on the listener at most ``timeout_s``;
        None on timeout. Samples for other ticks (late answers to earlier ticks) are dropped
        and returned in ``self.discarded``."""
        self.discarded = []
        give_up = time.monotonic() + timeout_s
        while True:
            for t in self.receive_tensions():
                if t.tick == tick:
                    return t
                self.discarded.append(t)
            left = give_up - time.monotonic()
            if left <= 0:
                return None
            # Listener.timed_wait rounds its timeout up to whole jiffies (SO_RCVTIMEO), but
            # returns as soon as the controller notifies; fine for lockstep, not for a
            # sub-millisecond real-time budget (see docs/ipc.md, timing contract 3).
            self.tension_listener.timed_wait(iox2.Duration.from_secs_f64(min(left, 0.1)))

    def request_stop(self) -> None:
        self.stop_line.request()

    def close(self) -> None:
        """Releases the ports and the node now (otherwise at garbage collection)."""
        for name in ("tension_listener", "tension_sub", "state_notifier", "state_pub"):
            port = getattr(self, name, None)
            if port is not None:
                port.delete()
                setattr(self, name, None)
        self.stop_line = None
        self._state_service = self._tension_service = None
        self.node = None


class Observer:
    """Subscribes to a rig's state and tension (and stop) topics; never opens a publisher or a
    notifier, so it can never command. It polls (no listener of its own), so it cannot slow
    the rig's notifications either; with 64-sample buffers, polling every few ms at 1 kHz
    loses nothing."""

    def __init__(self, rig: str, node_name: str = "py-observer"):
        self.rig = rig
        self.node = node(node_name)
        self.state_sub = subscriber(pubsub(self.node, rig, "state"), rig, "state")
        self.tension_sub = subscriber(pubsub(self.node, rig, "tension"), rig, "tension")
        self.stop_line = _StopLine(self.node, rig, can_request=False)

    def states(self):
        return receive_all(self.state_sub, StateSample)

    def tensions(self):
        return receive_all(self.tension_sub, TensionSample)

    def stop_requested(self) -> bool:
        return self.stop_line.requested()

    def close(self) -> None:
        for name in ("tension_sub", "state_sub"):
            port = getattr(self, name, None)
            if port is not None:
                port.delete()
                setattr(self, name, None)
        self.stop_line = None
        self.node = None


def finite(values) -> bool:
    return all(math.isfinite(v) for v in values)
