"""A small stand-in for the ROS 2 command line (`ros2`) on machines without ros2cli.

ros2cli is not installable from PyPI. This front end implements just the verbs that the
clot_ros README documents, with the same arguments and behaviour as ros2cli:

- ``ros2 run PKG EXE [args...]``: resolves ``EXE`` through the ament index like ros2run
  (``<prefix>/lib/<pkg>/`` of the first prefix in AMENT_PREFIX_PATH that has the package).
- ``ros2 param set/get/list`` and ``ros2 topic list/echo`` (:mod:`.graph_verbs`): same
  arguments and output as ros2cli Jazzy. There is no daemon: each call is a short-lived
  DDS participant that waits for discovery until what it needs shows up, at most
  ``--spin-time`` / ``--timeout`` seconds.

Whenever the real ros2cli is importable, the installed ``ros2`` script runs it instead.
"""

import argparse
import os
import stat
import sys

from clot_ros.ros2cli_standin.graph_verbs import VerbError, add_verbs

DESCRIPTION = (
    'clot_ros stand-in for the ROS 2 command line (ros2cli is not installed here). '
    'It implements only: run, param (set/get/list) and topic (list/echo), with the '
    'arguments and output of ros2cli; no daemon (each call discovers the graph itself). '
    'Install ROS 2 Jazzy for the full `ros2` tool; this front end then steps aside.')

WRAPPER_TEMPLATE = """#!/bin/sh
# Installed by clot_ros (python -m clot_ros.ros2cli_standin --install). Uses the real ros2cli
# when it is importable, else clot_ros's small stand-in.
if "{python}" -c 'import ros2cli' >/dev/null 2>&1; then
  exec "{python}" -c 'import sys; from ros2cli.cli import main; sys.exit(main())' "$@"
fi
exec "{python}" -m clot_ros.ros2cli_standin "$@"
"""


class Ros2Error(Exception):
    """A user-facing error, printed as one line like ros2cli does."""


def find_package_prefix(package: str) -> str:
    """Return the first AMENT_PREFIX_PATH prefix holding ``package`` in its ament index."""
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix and os.path.isfile(os.path.join(
                prefix, 'share', 'ament_index', 'resource_index', 'packages', package)):
            return prefix
    raise Ros2Error('Package not found')


def find_executable(package: str, executable: str) -> str:
    """Resolve an executable the way ros2run does: walk ``<prefix>/lib/<package>``."""
    base = os.path.join(find_package_prefix(package), 'lib', package)
    matches = []
    for dirpath, dirnames, filenames in os.walk(base):
        dirnames[:] = [d for d in dirnames if not d.startswith('.')]
        for name in filenames:
            path = os.path.join(dirpath, name)
            if name == executable and os.access(path, os.X_OK):
                matches.append(path)
    if not matches:
        raise Ros2Error('No executable found')
    if len(matches) > 1:
        raise Ros2Error('Multiple executables found:\n' + '\n'.join(f'- {m}' for m in matches))
    return matches[0]


def _cmd_run(args: argparse.Namespace) -> int:
    path = find_executable(args.package_name, args.executable_name)
    cmd = ([*args.prefix.split(), path] if args.prefix else [path]) + args.argv
    os.execv(cmd[0] if os.path.isabs(cmd[0]) else _which(cmd[0]), cmd)
    return 0  # not reached


def _which(name: str) -> str:
    for directory in os.environ.get('PATH', '').split(os.pathsep):
        candidate = os.path.join(directory, name)
        if os.access(candidate, os.X_OK):
            return candidate
    raise Ros2Error(f'prefix command not found: {name}')


def install_wrapper(bin_dir: str) -> str:
    """Write the ``ros2`` script into ``bin_dir`` (a virtual environment's bin)."""
    path = os.path.join(bin_dir, 'ros2')
    python = os.path.join(os.path.abspath(bin_dir), 'python')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(WRAPPER_TEMPLATE.format(python=python))
    os.chmod(path, os.stat(path).st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return path


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='ros2', description=DESCRIPTION)
    parser.add_argument('--install', metavar='BIN_DIR', help=argparse.SUPPRESS)
    verbs = parser.add_subparsers(dest='verb', metavar='Call `ros2 <command> -h` for more detail')
    run = verbs.add_parser('run', help='Run a package specific executable')
    run.add_argument('--prefix', help='Prefix command, which should go before the executable.')
    run.add_argument('package_name', help='Name of the ROS package')
    run.add_argument('executable_name', help='Name of the executable')
    run.add_argument('argv', nargs=argparse.REMAINDER, help='Pass arbitrary arguments')
    run.set_defaults(func=_cmd_run)
    add_verbs(verbs)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.install:
        print(install_wrapper(args.install), file=sys.stderr)
        return 0
    if not getattr(args, 'func', None):
        (getattr(args, 'verb_parser', None) or parser).print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except (Ros2Error, VerbError) as exc:
        print(exc, file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
    except BrokenPipeError:  # `ros2 topic list | head`
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == '__main__':
    sys.exit(main())
