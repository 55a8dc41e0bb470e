"""Camera tests: quiet a third-party DeprecationWarning once (pytest.ini makes them errors).

rosidl_generator_py imports lark, which imports the deprecated ``sre_parse`` the first time a
message type's support is loaded outside rclpy (as test/log/conftest.py explains).
"""

import warnings

with warnings.catch_warnings():
    warnings.simplefilter('ignore', DeprecationWarning)
    import rosidl_generator_py  # noqa: F401
