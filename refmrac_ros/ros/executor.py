"""A lean executor for the per-sample path (one node, or a container's several).

rclpy's ``SingleThreadedExecutor`` rebuilds its wait set in Python, with a
context manager per entity and a task object per callback, at every wake-up;
measured here that is about 0.2 ms per message, more than the message
itself.  :class:`SampleExecutor` waits on the node's subscriptions, timers
and services only, and on each wake-up drains every ready subscription
(so a burst from the leader costs one wake-up).  Callbacks run inline, in
the order timers, subscriptions, services.

It uses rclpy's own wait-set binding, the one the stock executor uses.
"""

from __future__ import annotations

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.subscription import Subscription

#: Wake-up at least this often to notice shutdown (ns).
POLL_NS = 100_000_000


class SampleExecutor:
    """Spin one node, or several in one process, until their context shuts down.

    Parameters
    ----------
    nodes : rclpy.node.Node or list of them
        Several nodes share the one wait set (a container, ``refmrac-run --compose``).
    """

    def __init__(self, nodes: Node | list[Node]) -> None:
        self.nodes = nodes if isinstance(nodes, list) else [nodes]
        self.context = self.nodes[0].context
        #: Optional callable; the loop ends when it returns True.
        self.stop_when = None

    def spin(self) -> None:
        nodes = self.nodes
        ctx = self.context
        while ctx.ok() and not (self.stop_when and self.stop_when()):
            subs = [s for node in nodes for s in node.subscriptions]
            timers = [t for node in nodes for t in node.timers if not t.is_canceled()]
            services = [s for node in nodes for s in node.services]
            ws = _rclpy.WaitSet(len(subs), 0, len(timers), 0, len(services), 0, ctx.handle)
            ws.clear_entities()
            for s in subs:
                ws.add_subscription(s.handle)
            for t in timers:
                ws.add_timer(t.handle)
            for s in services:
                ws.add_service(s.handle)
            try:
                ws.wait(POLL_NS)
            except Exception:  # the context was shut down while waiting
                if not ctx.ok():
                    return
                raise
            if not ctx.ok():
                return
            ready_t = ws.get_ready_entities("timer")
            ready_s = ws.get_ready_entities("subscription")
            ready_v = ws.get_ready_entities("service")
            for t in timers:
                if t.handle.pointer in ready_t and t.handle.is_timer_ready():
                    t.handle.call_timer()
                    t.callback()
            for s in subs:
                if s.handle.pointer in ready_s:
                    with_info = s._callback_type is Subscription.CallbackType.WithMessageInfo
                    while True:
                        taken = s.handle.take_message(s.msg_type, s.raw)
                        if taken is None:
                            break
                        if with_info:
                            s.callback(taken[0], taken[1])
                        else:
                            s.callback(taken[0])
            for s in services:
                if s.handle.pointer in ready_v:
                    request, header = s.handle.service_take_request(s.srv_type.Request)
                    if header is not None:
                        s.send_response(s.callback(request, s.srv_type.Response()), header)
