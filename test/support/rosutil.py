"""The one probe node of the live tests: an rclpy node that spins until a condition, calls services, sets parameters."""

from __future__ import annotations

import time

from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.parameter import Parameter


class Probe:
    """The test probe: an rclpy node with its single-threaded executor, spinning until a condition holds.

    ``own_context`` (the default) gives it a context of its own; ``own_context=False`` initialises rclpy's
    default context (the live tests' session probe, test/ros/conftest.py). Node methods are reached on the
    probe itself (``probe.create_subscription(...)``); ``executor`` is the executor that spins it.
    """

    def __init__(self, name: str = "probe", own_context: bool = True, executor_type=None):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.ctx = rclpy.context.Context() if own_context else rclpy.get_default_context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node(name, context=self.ctx)
        self.executor = (executor_type or SingleThreadedExecutor)(context=self.ctx)
        self.executor.add_node(self.node)

    def __getattr__(self, name: str):
        if name == "node":  # not yet set (during __init__): no recursion
            raise AttributeError(name)
        return getattr(self.node, name)

    def close(self) -> None:
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)

    def spin_until(self, cond, timeout: float, procs=()) -> bool:
        """Spin until ``cond()``; False on timeout; AssertionError as soon as a watched process exits."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)
            if cond():
                return True
            for p in procs:
                assert p.poll() is None, f"process exited with {p.returncode}: {p.args}"
        return False

    def call(self, srv_type, name: str, req, procs=()):
        """A service call, asked up to 3 times (a service can look ready before its reply path is matched)."""
        cli = self.node.create_client(srv_type, name)
        try:
            assert self.spin_until(cli.service_is_ready, 30, procs), f"no service {name}"
            for _ in range(3):
                fut = cli.call_async(req)
                if self.spin_until(fut.done, 10, procs):
                    return fut.result()
                cli.remove_pending_request(fut)
            raise AssertionError(f"no response from {name} to 3 requests")
        finally:
            self.node.destroy_client(cli)

    def set_params(self, target: str, procs=(), **values):
        msgs = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        return self.call(SetParameters, f"/{target}/set_parameters", SetParameters.Request(parameters=msgs), procs)

    def get_params(self, target: str, names, procs=()):
        req = GetParameters.Request(names=list(names))
        return self.call(GetParameters, f"/{target}/get_parameters", req, procs).values


def sync_follower(probe, topics, node: str = "sync", limit: int = 4000, timeout: float = 30.0):
    """The product's ``follow.Follower`` of the sync node ``node`` (its name as its diagnostics carry it:
    ``sync``, ``ns/sync``) for a test publishing on ``topics``: ``publish_paced`` waits on it as ``bag_replay``
    does, so that its pace is an upper bound.

    A reliable KEEP_LAST link loses samples once a reader is ``SENSOR_DEPTH`` messages behind on a topic; a test
    that publishes faster than real time on a loaded machine can get there (a sync node given a third of a
    core takes under 2x real time). ``limit`` 4000 against the tests' 10 000-deep queues.
    """
    from bridge_monitor.ros.follow import Follower, slots

    return Follower(probe.node, node, limit, timeout, slots(topics))


def publish_paced(probe, pubs, items, pace: float, *, follower=None, every: int = 64, stop=lambda: False) -> None:
    """Publish ``items`` ((stamp_ns, topic, type, data), stamp order) on ``pubs[topic]`` at most ``pace`` x real
    time of their stamps, letting the probe spin every ``every`` messages; with ``follower``
    (``sync_follower``), also wait while the sync node is more than its limit of messages of a topic behind
    (``Follower.keep_up``: up to its timeout, then on by wall time). Returns early when ``stop()``."""
    w0, t0 = time.monotonic(), items[0][0]
    slot_of = follower.slot_of if follower is not None else {}
    for n, (t, topic, _, data) in enumerate(items):
        pubs[topic].publish(data)
        if topic in slot_of:
            follower.sent[slot_of[topic]] += 1
        if n % every:
            continue
        probe.executor.spin_once(timeout_sec=max((t - t0) / 1e9 / pace - (time.monotonic() - w0), 0.0))
        waited = time.monotonic()
        if follower is not None and follower.keep_up(lambda s: probe.executor.spin_once(timeout_sec=s), stop):
            w0 += time.monotonic() - waited  # the pace counts from where publishing resumed
        if stop():
            return
