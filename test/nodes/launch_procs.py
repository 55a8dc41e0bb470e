"""The launch file's node set as separate processes in one process group (no launch package).

``ros2 launch clot_ros rig.launch.py`` starts what :func:`clot_ros.ros.launch_plan.rig_plan`
answers; :func:`command_lines` gives each node the command line launch_ros gives it (the
params file, then ``use_sim_time`` and the given arguments: the last source wins), and
:func:`start_group` starts them as a terminal's foreground job (one process group), so a test
can send the group a Ctrl-C as a terminal does.
"""

from pathlib import Path
import subprocess

import node_procs as procs

from clot_ros.ros.launch_plan import NOT_GIVEN, PARAMETER_ARGUMENTS, SWITCHES, rig_plan

ROOT = Path(__file__).resolve().parents[2]
PARAMS_FILE = ROOT / 'config' / 'params.yaml'


def _value(value: object) -> str:
    if isinstance(value, list):
        return '[' + ','.join(str(item) for item in value) + ']'
    return str(value)


def command_lines(params_file: Path = PARAMS_FILE, **given: str) -> dict[str, list[str]]:
    """Return each launched node's command line for launch arguments ``given`` (name: argv)."""
    arguments = dict.fromkeys(PARAMETER_ARGUMENTS, NOT_GIVEN)
    arguments.update({name: default for name, (default, _) in SWITCHES.items()})
    arguments.update(params_file=str(params_file), namespace='', protocol='')
    arguments.update(given)
    lines = {}
    for launched in rig_plan(arguments):
        args = [str(procs.INSTALL_PREFIX / 'lib' / 'clot_ros' / launched.name), '--ros-args',
                '-r', f'__node:={launched.name}']
        if arguments['namespace']:
            args += ['-r', f'__ns:=/{arguments["namespace"].strip("/")}']
        args += ['--params-file', str(params_file)]
        if launched.sim_time:
            args += ['-p', 'use_sim_time:=true']
        for name, value in launched.parameters.items():
            args += ['-p', f'{name}:={_value(value)}']
        lines[launched.name] = args
    return lines


def start_group(commands: list[list[str]], cwd: Path, domain: int) -> list[subprocess.Popen]:
    """Start ``commands`` in one new process group; each one's output in ``cwd/<i>.out``."""
    started: list[subprocess.Popen] = []
    env = procs.env(domain)
    for i, args in enumerate(commands):
        out = open(cwd / f'{i}.out', 'w')  # noqa: SIM115 - closed with the process
        group = 0 if not started else started[0].pid
        started.append(subprocess.Popen(args, cwd=cwd, env=env, stdout=out,
                                        stderr=subprocess.STDOUT, process_group=group))
        out.close()
    return started


def catches_stop_signals(proc: subprocess.Popen) -> bool:
    """Whether ``proc`` has its own SIGTERM handler (the entry point's first line has run).

    Python itself handles SIGINT from its start; SIGTERM only once clot_ros.ros.entry caught
    it (``SigCgt`` of /proc/PID/status, bit 15).
    """
    try:
        status = Path(f'/proc/{proc.pid}/status').read_text()
    except OSError:
        return False
    mask = next(line.split()[1] for line in status.splitlines() if line.startswith('SigCgt'))
    return bool(int(mask, 16) & (1 << (15 - 1)))
