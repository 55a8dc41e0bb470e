"""ROS domains of their own for test and benchmark processes (one machine, many runs).

A development aid, not part of the installed package: the tests import it (test/ is on
pytest's path), the benchmarks put test/ on ``sys.path`` first.

:func:`reserve_domain` takes a ROS_DOMAIN_ID from ``domain_coordinator`` (ROS 2's tool for
this: it binds one port per domain, so two processes never hold the same one) for the module
that calls it: it is held until :func:`release_domains_of` that module (test/conftest.py does
it when the module's tests are done) or until the process exits. :func:`held_domain` holds
one while its ``with`` block runs (the test fixture ``domain``: one test's domain). Two ``make
test`` or benchmark runs on one machine then never see each other's nodes. A test process holds
at most one per test module (some 47, at collection) and fewer as its modules finish;
domain_coordinator has 100, enough for two suites of one process each, or one suite on two
pytest-xdist workers (each collects every module: ``make test``'s default). A released number
is not taken again by this process before the others have been (the selection goes on from the
last one), so a test never starts on a domain where an earlier test's participants linger.
``domain_coordinator`` is a test dependency (package.xml, requirements.txt), imported only
when a domain is reserved.
"""

from collections.abc import Iterator
import contextlib
import sys

_reserved: dict[str, contextlib.ExitStack] = {}  # by the reserving module's name
_next_domain = [0]
DOMAINS = 100  # domain_coordinator's range: 1 to 100


def _next() -> int:
    """Continue domain_coordinator's default selection (1, 2, ..., 100) across calls."""
    _next_domain[0] += 1
    return (_next_domain[0] - 1) % DOMAINS + 1


def reserve_domain() -> int:
    """Return a ROS domain that no other process on this machine holds, for the caller's module.

    Held until :func:`release_domains_of` that module, or until the process exits.
    """
    import domain_coordinator

    owner = str(sys._getframe(1).f_globals.get('__name__', '__main__'))
    stack = _reserved.setdefault(owner, contextlib.ExitStack())
    return int(stack.enter_context(domain_coordinator.domain_id(_next)))


def release_domains_of(module: str) -> None:
    """Give back the domains :func:`reserve_domain` took for ``module`` (its tests are done)."""
    stack = _reserved.pop(module, None)
    if stack is not None:
        stack.close()


@contextlib.contextmanager
def held_domain() -> Iterator[int]:
    """Hold a ROS domain that no other process on this machine holds while the block runs."""
    import domain_coordinator

    with domain_coordinator.domain_id(_next) as domain:
        yield int(domain)
