"""`python -m clot_ros` is the `clot-ros` command line."""

from clot_ros.cli import entry

entry()
