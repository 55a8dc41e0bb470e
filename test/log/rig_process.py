"""A rig process for the crash tests: the fake rig (and optionally a recorder) in one executor.

    python rig_process.py OUTPUT_DIR DOMAIN_ID [--pause-after STEPS] [--no-recorder]

With the recorder (like sim_node) it runs at full speed; after ``--pause-after`` steps it stops
publishing, prints ``PAUSED <simulated ns of the last step> <log path>`` and keeps spinning
until it is killed. Without the recorder it publishes one step per 10 ms of wall time.
"""

import argparse
from pathlib import Path
import sys
import warnings

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

with warnings.catch_warnings():
    warnings.simplefilter('ignore', DeprecationWarning)
    import rosidl_generator_py  # noqa: F401

from fake_rig import DT_NS, FakeRig, make_context  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import ExternalShutdownException  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from clot_ros.nodes.recorder_node import RecorderNode  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('output_dir')
    parser.add_argument('domain_id', type=int)
    parser.add_argument('--pause-after', type=int, default=0)
    parser.add_argument('--no-recorder', action='store_true')
    args = parser.parse_args()
    context = make_context(args.domain_id)
    executor = EventsExecutor(context=context)  # sim_node's executor
    recorder = None
    if not args.no_recorder:
        recorder = RecorderNode(context=context, parameter_overrides=[
            Parameter('output_dir', value=args.output_dir)])
        executor.add_node(recorder)
    rig = FakeRig(context)
    for node in rig.nodes:
        executor.add_node(node)
    state = {'paused': False}

    def tick():
        if state['paused']:
            return
        for _ in range(1 if args.no_recorder else 20):
            rig.step()
            if args.pause_after and rig.step_index >= args.pause_after:
                state['paused'] = True
                last_ns = (rig.step_index - 1) * DT_NS
                print(f'PAUSED {last_ns} {recorder.log_path if recorder else ""}', flush=True)
                return

    rig.sim.create_timer(0.01 if args.no_recorder else 0.001, tick)
    try:
        while context.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if recorder is not None:
            recorder.close()
        rclpy.try_shutdown(context=context)
    return 0


if __name__ == '__main__':
    sys.exit(main())
