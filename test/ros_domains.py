"""ROS domains for the tests: each one reserved on this machine for the life of the test process.

``reserve_domain()`` takes a ROS_DOMAIN_ID from ``domain_coordinator`` (ROS 2's own tool:
it binds a port per domain, so two processes never hold the same one) and keeps it until the
process exits. Each test module takes its own; two ``make test`` runs on one machine get
disjoint domains and never see each other's nodes. Discovery stays on this host
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, set by ``test/conftest.py``).
"""

import contextlib

import domain_coordinator

_reserved = contextlib.ExitStack()


class _Selector:
    """domain_coordinator's default selector, continued across calls (1, 2, ..., 100)."""

    next_domain = 0

    def __call__(self) -> int:
        _Selector.next_domain += 1
        return (_Selector.next_domain - 1) % 100 + 1


def reserve_domain() -> int:
    """Return a ROS domain that no other process on this machine holds, kept until exit."""
    return _reserved.enter_context(domain_coordinator.domain_id(_Selector()))
