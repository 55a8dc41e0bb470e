"""``python -m clot_ros.ros2cli_standin``: the stand-in ``ros2`` command."""

import sys

from clot_ros.ros2cli_standin.frontend import main

sys.exit(main())
