"""ROS domains of their own for test and benchmark processes (one machine, many runs).

A development aid, not part of the installed package: the tests import it (test/ is on
pytest's path), the benchmarks put test/ on ``sys.path`` first.

:func:`reserve_domain` takes a ROS_DOMAIN_ID from ``domain_coordinator`` (ROS 2's tool for
this: it binds one port per domain, so two processes never hold the same one) and keeps it
until the process exits. Two ``make test`` or benchmark runs on one machine then never see
each other's nodes. ``domain_coordinator`` is a test dependency (package.xml, requirements.txt),
imported only when a domain is reserved.
"""

import contextlib

_reserved = contextlib.ExitStack()
_next_domain = [0]
DOMAINS = 100  # domain_coordinator's range: 1 to 100


def _next() -> int:
    """Continue domain_coordinator's default selection (1, 2, ..., 100) across calls."""
    _next_domain[0] += 1
    return (_next_domain[0] - 1) % DOMAINS + 1


def reserve_domain() -> int:
    """Return a ROS domain that no other process on this machine holds, kept until exit."""
    import domain_coordinator

    return int(_reserved.enter_context(domain_coordinator.domain_id(_next)))
