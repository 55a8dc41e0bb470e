"""Serialised (CDR) messages: templates that publish without rclpy's conversion, and readers.

The rig's high-rate topics (``/clock``, joint states, pump values, pose, twist, wrenches) are
fixed-layout messages whose only changing fields are the header stamp and a few doubles. A
:class:`CdrTemplate` serialises one such message once with rclpy, finds where each changing
double lies, and afterwards packs new values straight into a copy of those bytes. Publishing
the bytes (``Publisher.publish(bytes)``) costs a third of publishing the message object (no
Python-to-C conversion, no serialisation), and subscribers, the recorder included, receive
what rclpy would have sent: ``test/log/test_log_cdr.py`` compares the two bit for bit, except
for the alignment padding, which rclpy's serialiser leaves uninitialised (whatever the buffer
held before) and a template sets to zero (so that the same values give the same bytes).

The templates of the rig's 50 Hz messages (``/clock``, pose, twist, wrenches, joint states,
pump values) are at the end. :class:`StampedCdr` does the same for messages of which only the
header stamp (and a trailing ``uint8[]``: an image's pixels) change; :func:`header_stamp_ns`
and :func:`pose_from_cdr` read serialised messages without deserialising them (the recorder,
the camera).
"""

from collections.abc import Callable, Sequence
import struct
from typing import Any

from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from rosidl_parser import definition
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from clot_ros.ros.topics import FRAME_ID, MAGNET_JOINT_NAMES

# Doubles that appear nowhere else in a rig message (their bytes are searched for).
_SENTINEL_BASE = 1.2345678910111213e-301


class CdrTemplate:
    """Serialise instances of a fixed-layout message by packing its doubles into a template.

    :param message: an instance with every constant field set (frame id, joint names, ...).
    :param set_values: ``set_values(message, values)`` writes the ``count`` changing doubles
        into the message, in the order :meth:`pack` receives them.
    :param count: how many doubles change.
    :param stamped: whether the message starts with a ``std_msgs/Header`` (or is a
        ``builtin_interfaces/Time`` first field, like ``rosgraph_msgs/Clock``) whose stamp
        :meth:`pack` sets.
    :param stamp_offset: where that stamp lies in the serialised bytes (4: right after the
        encapsulation; 8 for a first header inside a sequence, as in tf2_msgs/TFMessage).
    """

    def __init__(self, message: Any,
                 set_values: Callable[[Any, Sequence[float]], None] | None,
                 count: int, stamped: bool = True, stamp_offset: int = 4) -> None:
        sentinels = [_SENTINEL_BASE * (i + 2) for i in range(count)]
        if set_values is not None:
            set_values(message, sentinels)
        data = serialize_message(message)
        little = data[1] == 1
        endian = '<' if little else '>'
        offsets = []
        for value in sentinels:
            packed = struct.pack(endian + 'd', value)
            at = data.find(packed)
            if at < 0 or data.find(packed, at + 1) >= 0:
                raise ValueError(f'{type(message).__name__}: cannot place value {value!r}')
            offsets.append(at)
        # Contiguous doubles are packed with one call.
        self._runs: list[tuple[int, int, int, struct.Struct]] = []
        start = 0
        for i in range(1, count + 1):
            if i == count or offsets[i] != offsets[i - 1] + 8:
                self._runs.append((offsets[start], start, i,
                                   struct.Struct(f'{endian}{i - start}d')))
                start = i
        self.padding = _padding(data, message, offsets)
        template = bytearray(data)
        for i in self.padding:
            template[i] = 0
        self._template = bytes(template)
        self._stamp = struct.Struct(endian + 'iI') if stamped else None
        self._stamp_offset = stamp_offset
        self._single = (len(self._runs) == 1 and self._runs[0][1] == 0
                        and self._runs[0][2] == count)

    def pack(self, stamp_ns: int, values: Sequence[float] = ()) -> bytes:
        """Return the serialised message with header stamp ``stamp_ns`` and ``values``."""
        buffer = bytearray(self._template)
        if self._stamp is not None:
            sec, nanosec = divmod(stamp_ns, 1_000_000_000)
            self._stamp.pack_into(buffer, self._stamp_offset, sec, nanosec)
        if self._single:
            offset, _, _, packer = self._runs[0]
            packer.pack_into(buffer, offset, *values)
        else:
            for offset, first, end, packer in self._runs:
                packer.pack_into(buffer, offset, *values[first:end])
        return bytes(buffer)


_SIZES = {'boolean': 1, 'octet': 1, 'char': 1, 'int8': 1, 'uint8': 1, 'int16': 2,
          'uint16': 2, 'int32': 4, 'uint32': 4, 'float': 4, 'int64': 8, 'uint64': 8,
          'double': 8}


def _padding(data: bytes, message: Any, value_offsets: list[int]) -> list[int]:
    """Return the positions of ``data`` that are alignment padding (classic CDR layout).

    Walks ``message``'s fields as Fast CDR lays them out (primitives aligned to their size,
    relative to the payload after the 4-byte encapsulation header; strings and sequences
    with a 4-byte length; a sequence of primitives aligned to its element size even when
    empty) and checks that the walk ends where ``data`` does.
    """
    padding: list[int] = []
    position = [0]  # payload offset

    def align(size: int) -> None:
        skip = -position[0] % size
        padding.extend(range(4 + position[0], 4 + position[0] + skip))
        position[0] += skip

    def primitive(size: int, count: int = 1) -> None:
        align(size)
        position[0] += size * count

    def string(value: str) -> None:
        primitive(4)
        position[0] += len(value.encode()) + 1

    def value_of(kind: Any, value: Any) -> None:
        if isinstance(kind, definition.BasicType):
            primitive(_SIZES[kind.typename])
        elif isinstance(kind, (definition.UnboundedString, definition.BoundedString)):
            string(value)
        elif isinstance(kind, definition.NamespacedType):
            fields(value)
        elif isinstance(kind, definition.AbstractNestedType):
            if isinstance(kind, definition.AbstractSequence):
                primitive(4)
            element = kind.value_type
            if isinstance(element, definition.BasicType):
                primitive(_SIZES[element.typename], len(value))
            else:
                for item in value:
                    value_of(element, item)
        else:
            raise ValueError(f'{type(message).__name__}: no CDR layout for {kind!r}')

    def fields(msg: Any) -> None:
        for slot, kind in zip(msg.__slots__, msg.SLOT_TYPES):
            value_of(kind, getattr(msg, slot.lstrip('_')))

    fields(message)
    if 4 + position[0] != len(data):
        raise ValueError(f'{type(message).__name__}: CDR layout of {4 + position[0]} bytes, '
                         f'rclpy serialised {len(data)}')
    padding_set = set(padding)
    if any(offset + i in padding_set for offset in value_offsets for i in range(8)):
        raise ValueError(f'{type(message).__name__}: a value overlaps the padding')
    return padding


_PROBE_STAMP = (0x12345678, 0x0ABCDEF0)
_STAMP_LE = struct.Struct('<iI')
_STAMP_BE = struct.Struct('>iI')


class StampedCdr:
    """A message serialised once; each time only its header stamp (and trailing data) change.

    Publishing bytes skips rclpy's Python-to-C conversion and serialisation of the whole
    message. The template is checked when built: little-endian CDR, header stamp right after
    the 4-byte encapsulation, and (``data_len`` > 0) the message ending in a ``uint8[]`` of
    that length. ``ok`` is False otherwise, and the caller publishes the message object.
    """

    def __init__(self, msg: Any, data_len: int = 0) -> None:
        self.message = msg
        msg.header.stamp.sec, msg.header.stamp.nanosec = _PROBE_STAMP
        data = serialize_message(msg)
        end = len(data) - data_len
        self.ok = (data[:2] == b'\x00\x01' and data[4:12] == _STAMP_LE.pack(*_PROBE_STAMP)
                   and end >= 16
                   and (data_len == 0 or struct.unpack_from('<I', data, end - 4)[0] == data_len))
        self._prefix = bytearray(data[:end])
        self._data_len = data_len

    def pack(self, sec: int, nanosec: int, payload: bytes = b'') -> bytes:
        """Return the message serialised, stamped (sec, nanosec), ending in ``payload``."""
        if len(payload) != self._data_len:
            raise ValueError(f'payload of {len(payload)} bytes, template for {self._data_len}')
        _STAMP_LE.pack_into(self._prefix, 4, sec, nanosec)
        return bytes(self._prefix) + payload


def header_stamp_ns(data: bytes) -> int | None:
    """Return the stamp (ns) of serialised bytes whose first field is a Header or a Time.

    None when ``data`` is too short to hold one.
    """
    if len(data) < 12:
        return None
    sec, nanosec = (_STAMP_LE if data[1] == 1 else _STAMP_BE).unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


def pose_from_cdr(data: bytes) -> tuple[float, float, float, float, float, float, float] | None:
    """Position (x, y, z) and quaternion (x, y, z, w) of a serialised PoseStamped.

    Reads the little-endian CDR layout (header stamp, frame id, then 7 doubles 8-aligned);
    None when the bytes are not laid out that way (then deserialise them with rclpy).
    """
    if len(data) < 16 or data[:2] != b'\x00\x01':
        return None
    (length,) = struct.unpack_from('<I', data, 12)
    start = 4 + ((12 + length + 7) & ~7)  # alignment counts from the end of the encapsulation
    if len(data) != start + 56:
        return None
    return struct.unpack_from('<7d', data, start)


# --- the rig's 50 Hz messages, published as bytes --------------------------------------------
def _stamped(cls: type) -> Any:
    msg = cls()
    msg.header.frame_id = FRAME_ID
    return msg


def clock_template() -> CdrTemplate:
    """Return the ``/clock`` template: rosgraph_msgs/Clock, stamp only."""
    return CdrTemplate(ClockMsg(), None, 0)


def _set_pose(msg: PoseStamped, v: Sequence[float]) -> None:
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z, o.x, o.y, o.z, o.w = v


def pose_template() -> CdrTemplate:
    """Return the ``/robot/pose`` template: position x, y, z, orientation x, y, z, w."""
    return CdrTemplate(_stamped(PoseStamped), _set_pose, 7)


def _set_twist(msg: TwistStamped, v: Sequence[float]) -> None:
    a, b = msg.twist.linear, msg.twist.angular
    a.x, a.y, a.z, b.x, b.y, b.z = v


def twist_template() -> CdrTemplate:
    """Return the ``/robot/twist`` template: linear x, y, z, angular x, y, z."""
    return CdrTemplate(_stamped(TwistStamped), _set_twist, 6)


def _set_wrench(msg: WrenchStamped, v: Sequence[float]) -> None:
    a, b = msg.wrench.force, msg.wrench.torque
    a.x, a.y, a.z, b.x, b.y, b.z = v


def wrench_template(frame_id: str = FRAME_ID) -> CdrTemplate:
    """Return the ``/robot/*_wrench`` template: force x, y, z, torque x, y, z."""
    msg = WrenchStamped()
    msg.header.frame_id = frame_id
    return CdrTemplate(msg, _set_wrench, 6)


def _set_joints(msg: JointState, v: Sequence[float]) -> None:
    msg.position = [v[0], v[1]]
    msg.velocity = [v[2], v[3]]
    msg.effort = [v[4], v[5]]


def joint_state_template() -> CdrTemplate:
    """Return the ``/magnets/joint_states`` template: φ, ω, then effort, each of both magnets.

    Empty frame id (joint states are not in a frame, as robot_state_publisher expects).
    """
    msg = JointState()
    msg.name = list(MAGNET_JOINT_NAMES)
    return CdrTemplate(msg, _set_joints, 6)


def _set_float64(msg: Float64, v: Sequence[float]) -> None:
    msg.data = v[0]


def float64_template() -> CdrTemplate:
    """Return a std_msgs/Float64 template (no stamp): the pump's two values."""
    return CdrTemplate(Float64(), _set_float64, 1, stamped=False)
