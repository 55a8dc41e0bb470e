"""Log tests: quiet a third-party DeprecationWarning once (pytest.ini turns warnings into errors).

rosidl_generator_py imports lark, which imports the deprecated ``sre_parse``; it happens the
first time a message type's support is loaded from a non-rclpy module (here: the recorder's
ParameterEvent subscription).
"""

import warnings

with warnings.catch_warnings():
    warnings.simplefilter('ignore', DeprecationWarning)
    import rosidl_generator_py  # noqa: F401
