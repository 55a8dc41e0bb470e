"""The `clot-ros` command line: offline work (sweep, validate, calibrate, study, info, report).

Each subcommand lives in its own module under :mod:`clot_ros.commands` and exposes
``add_arguments(parser)`` and ``run(args) -> int``. The modules import their heavy
dependencies inside ``run`` so that ``clot-ros info`` does not pay for numba and
``clot-ros sweep`` does not import matplotlib.

The console script (and ``python -m clot_ros``) is :func:`entry`: :func:`main`, then SIGINT is
ignored while the interpreter shuts down, as the rig executables do (:mod:`clot_ros.ros.entry`;
SIGTERM still ends a shutdown that hangs). Python's finalisation puts the default SIGINT
handler back and runs distributed's atexit hooks (the embedded Dask cluster closes there); a
Ctrl-C that landed then killed the process: exit status -2, with no line. A Ctrl-C during the
command's imports could do the same after its line (CPython's memory of an interrupted string
evaluation: :func:`entry`). (The process is not ended with ``os._exit`` as the rig's are:
multiprocessing's finalisers, which unlink the cluster's semaphores, run at exit; skipped, its
resource tracker warns of leaked semaphores.)
"""

import argparse
import importlib
import signal
import sys

from clot_ros import __version__

# subcommand name -> (module, one-line help)
SUBCOMMANDS = {
    'sweep': ('clot_ros.commands.sweep', 'removal rate vs actuation frequency (Fig. 9)'),
    'validate': ('clot_ros.commands.validate', 'compare the default model with the paper'),
    'calibrate': ('clot_ros.commands.calibrate', 'fit the free model coefficients to data'),
    'study': ('clot_ros.commands.study', 'design study over model values (resumable, Dask)'),
    'info': ('clot_ros.commands.info', 'summarise an MCAP run log'),
    'report': ('clot_ros.commands.report', 'plots and a summary of an MCAP run log'),
    'control': ('clot_ros.commands.control', 'the rate controller against the model, offline'),
}


class UserError(Exception):
    """An error caused by the user's input; printed as one line, never as a traceback."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='clot-ros', description='clot_ros offline tools (simulation sweeps, logs).')
    parser.add_argument('--version', action='version', version=f'clot-ros {__version__}')
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        sub = subparsers.add_parser(name, help=help_text, description=help_text)
        sub.set_defaults(_module=module_name)
        importlib.import_module(module_name).add_arguments(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    command = 'clot-ros'
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        command = f'clot-ros {args.command}'
        module = importlib.import_module(args._module)
        return int(module.run(args) or 0)
    except UserError as exc:
        print(f'{command}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # a command may say what it kept: raise it with a message
        detail = f' ({exc})' if str(exc) else ''
        print(f'{command}: interrupted{detail}', file=sys.stderr)
        return 130
    except Exception as exc:
        # A Ctrl-C inside a C extension's initialisation (matplotlib's, imported for a plot)
        # comes back as "ImportError: initialization failed" raised from the KeyboardInterrupt.
        if not _raised_by_ctrl_c(exc):
            raise
        print(f'{command}: interrupted', file=sys.stderr)
        return 130


def _raised_by_ctrl_c(exc: BaseException) -> bool:
    """Whether a KeyboardInterrupt is among the causes of ``exc``."""
    seen: set[int] = set()
    cause: BaseException | None = exc
    while cause is not None and id(cause) not in seen:
        if isinstance(cause, KeyboardInterrupt):
            return True
        seen.add(id(cause))
        cause = cause.__cause__ or cause.__context__
    return False


def entry() -> None:
    """Run :func:`main` and exit with its status, ignoring Ctrl-C from its return on."""
    code = 130  # a Ctrl-C that escaped main()'s own handling (it landed in its last lines)
    try:
        code = main()
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # finalisation keeps an ignored one
        # CPython kills itself with SIGINT at its exit (status -2, after the command's line)
        # when the last source string it evaluated (exec or eval of a str: dataclasses builds
        # each class's methods so, at import) ended in KeyboardInterrupt, even one caught and
        # handled since: a Ctrl-C during the command's imports. Evaluating a string that ends
        # normally resets that state.
        exec('')  # noqa: S102 - an empty string, see above
    sys.exit(code)
