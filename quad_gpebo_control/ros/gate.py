"""Gates: inputs that open only once a node's outputs reach their readers (:class:`InputGate`,
``wait_for_subscribers``); steps the plant integrates past only once the recorder wrote them (:class:`AckGate`,
``wait_for_recorder``)."""

from __future__ import annotations

import time
from typing import Callable, Sequence

__all__ = ["InputGate", "AckGate", "publisher_matched"]


def publisher_matched(node, publisher) -> bool:
    """``publisher`` (writer side) is matched with every subscription the graph shows on its topic.

    Delivery of a reliable sample is decided on the writer's side: a writer sends to, and keeps
    until acknowledged, only the readers it has matched. Seeing a subscription in the graph (or a
    reader seeing our writer) does not mean our writer has matched it yet; under load the gap
    was seen to last seconds (a listener lost the first 59 estimates).
    """
    return publisher.get_subscription_count() >= node.count_subscribers(publisher.topic_name)


class InputGate:
    """Subscribe to a node's inputs only once its outputs reach their subscribers (``wait_for_subscribers``).

    ``wanted`` > 0: every publisher in ``main`` must be matched with >= ``wanted`` subscriptions,
    and every publisher in ``main`` and ``others`` with every subscription the graph shows on its
    topic (:func:`publisher_matched`; a subscription that never matches, e.g. one asking for an
    incompatible QoS, is waited for at most ``GRAPH_TIMEOUT`` s, then named in a warning); then
    ``open_inputs()`` is called, once. A lockstep plant starts when its pose topic has its
    subscribers, so a node gated this way cannot get the first pose before its own answers are
    sure to reach the next node (and a recorder or another stack listening): the chain plant ->
    observer -> controller is matched writer by writer before step 0. ``wanted`` = 0: the inputs
    open at once (a node used on its own, with a bag, ...).
    """

    PERIOD = 0.02  # s between checks (steady clock)
    GRAPH_TIMEOUT = 5.0  # s: longest wait, once ``wanted`` is met, for subscriptions the graph shows

    def __init__(self, node, wanted: int, main: Sequence, others: Sequence, open_inputs: Callable[[], None]):
        self.node, self.wanted, self.main, self.others = node, int(wanted), tuple(main), tuple(others)
        self.open_inputs = open_inputs
        self.graph_deadline: float | None = None
        if self.wanted <= 0:
            open_inputs()
        else:
            from rclpy.clock import Clock, ClockType

            self.timer = node.create_timer(self.PERIOD, self._check, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _check(self) -> None:
        if not all(p.get_subscription_count() >= self.wanted for p in self.main):
            return
        node = self.node
        unmatched = [p.topic_name for p in self.main + self.others if not publisher_matched(node, p)]
        if unmatched:
            now = time.monotonic()
            self.graph_deadline = self.graph_deadline or now + self.GRAPH_TIMEOUT
            if now < self.graph_deadline:
                return
            node.get_logger().warning(f"not matched after {self.GRAPH_TIMEOUT:g} s with every subscription "
                                      f"the graph shows on {', '.join(unmatched)}: opening the inputs anyway")
        self.timer.cancel()
        node.destroy_timer(self.timer)
        self.open_inputs()


class AckGate:
    """The recorder's acknowledgements as the plant's step gate (:class:`quad_sim.stepping.StepGate`).

    The recorder (:mod:`quad_gpebo_control.bag.recording`) publishes on ``recorder/ack`` the step of which it has
    written every per-step topic; :meth:`on_ack` takes each (the plant node decodes them). Step k is released
    once it is acknowledged; the gate is present while ``publishers()`` (the count of ``recorder/ack`` publishers
    the plant node sees) is not 0.
    """

    what = "the recorder's recorder/ack publisher"

    def __init__(self, publishers: Callable[[], int]):
        self.publishers = publishers
        self.acked = -1

    def on_ack(self, j: int) -> None:
        """The recorder acknowledged step ``j`` (and so every step before it)."""
        if j > self.acked:
            self.acked = j

    def released(self, k: int) -> bool:
        return self.acked >= k

    def present(self) -> bool:
        return self.publishers() > 0
