"""The `clot-ros` command line: offline work (sweep, validate, calibrate, study, info, report).

Each subcommand lives in its own module under :mod:`clot_ros.commands` and exposes
``add_arguments(parser)`` and ``run(args) -> int``. The modules import their heavy
dependencies inside ``run`` so that ``clot-ros info`` does not pay for numba and
``clot-ros sweep`` does not import matplotlib.
"""

import argparse
import importlib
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
