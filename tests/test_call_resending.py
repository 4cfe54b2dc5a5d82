"""node_utils.call_resending: a lost response costs one resend, not the call (ros2/ros2#1253)."""

from __future__ import annotations

import pytest

from anymal_prior_sim.node_utils import ServiceTimeout, call_resending


class _Future:
    def __init__(self, answers: bool):
        self._done = answers

    def done(self) -> bool:
        return self._done

    def result(self) -> str:
        return "response"


class _Client:
    """A client that finds the service after ``ready_after`` spins and loses the first ``lost`` responses."""

    def __init__(self, lost: int, ready_after: int = 0):
        self.lost, self.ready_after, self.sent, self.spins = lost, ready_after, 0, 0

    def service_is_ready(self) -> bool:
        return self.spins >= self.ready_after

    def call_async(self, request: object) -> _Future:
        self.sent += 1
        return _Future(answers=self.sent > self.lost)

    def spin(self) -> None:
        self.spins += 1


@pytest.mark.parametrize("lost", [0, 1, 3])
def test_each_lost_response_costs_one_resend(lost: int) -> None:
    client = _Client(lost=lost, ready_after=2)
    response = call_resending(client, object(), client.spin, timeout=5.0, resend_s=0.01)
    assert response == "response"
    assert client.sent == lost + 1


def test_no_response_at_all_is_a_timeout_that_counts_the_requests() -> None:
    client = _Client(lost=10**9)
    with pytest.raises(ServiceTimeout, match=r"response of /sim/reset \((\d+) requests sent\)"):
        call_resending(client, object(), client.spin, timeout=0.1, resend_s=0.02, what="/sim/reset")
    assert client.sent >= 3


def test_a_service_never_offered_is_a_timeout_that_says_so() -> None:
    client = _Client(lost=0, ready_after=10**9)
    with pytest.raises(ServiceTimeout, match="to be offered"):
        call_resending(client, object(), client.spin, timeout=0.05, what="/sim/set_terrain")
    assert client.sent == 0
