"""The ``virtual_camera`` executable: the camera node alone, on the shared rig main.

The node's module is imported inside :func:`~clot_ros.nodes.lifecycle.run_nodes`, so that a
broken ``config/camera.yaml`` (read when the camera's configuration module is imported) ends
the program with one line and exit code 2, as every other bad start-up input does.
"""

import sys

from clot_ros.nodes.lifecycle import run_nodes

PROGRAM = 'virtual_camera'


def _build(context):
    from clot_ros.nodes.virtual_camera_node import VirtualCameraNode
    return [VirtualCameraNode(context=context)]


def main(args: list[str] | None = None) -> int:
    """Run the camera alone (clean Ctrl-C/SIGTERM, one-line bad input)."""
    return run_nodes(PROGRAM, _build, args)


if __name__ == '__main__':
    sys.exit(main())
