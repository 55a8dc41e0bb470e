"""CDR templates give the bytes rclpy serialises, bit for bit, for the rig's fast topics.

Except for alignment padding: rclpy's serialiser leaves it as whatever its buffer held; a
template writes zeros there.
"""

import math
import random

from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from clot_ros.ros import cdr
from clot_ros.ros.cdr import CdrTemplate


def _values(rng: random.Random, n: int) -> list[float]:
    pool = [0.0, -0.0, 1.0, -1e-300, 5e-324, 1e308, math.pi, math.inf, -math.inf]
    return [rng.choice(pool) if rng.random() < 0.2 else rng.uniform(-1e3, 1e3) * 10.0 **
            rng.randint(-12, 3) for _ in range(n)]


def _same(template: CdrTemplate, packed: bytes, msg) -> bool:
    expected = serialize_message(msg)
    if len(packed) != len(expected) or deserialize_message(packed, type(msg)) != msg:
        return False
    padding = set(template.padding)
    return all(packed[i] == 0 if i in padding else packed[i] == expected[i]
               for i in range(len(packed)))


def _stamp(t_ns, msg):
    sec, nanosec = divmod(t_ns, 1_000_000_000)
    msg.sec, msg.nanosec = sec, nanosec


def test_templates_match_rclpy_serialisation():
    rng = random.Random(7)
    templates = {
        'clock': cdr.clock_template(),
        'pose': cdr.pose_template(),
        'twist': cdr.twist_template(),
        'wrench': cdr.wrench_template(),
        'joints': cdr.joint_state_template(),
        'float64': cdr.float64_template(),
    }
    def check(name, values, msg, stamp_ns=None):
        template = templates[name]
        return _same(template, template.pack(t_ns if stamp_ns is None else stamp_ns, values), msg)

    for _ in range(500):
        t_ns = rng.choice([0, 20_000_000, rng.randrange(0, 2**31 * 1_000_000_000)])
        v = _values(rng, 7)
        clock = Clock()
        _stamp(t_ns, clock.clock)
        assert check('clock', (), clock)
        pose = PoseStamped()
        pose.header.frame_id = 'catheter'
        _stamp(t_ns, pose.header.stamp)
        p, o = pose.pose.position, pose.pose.orientation
        p.x, p.y, p.z, o.x, o.y, o.z, o.w = v
        assert check('pose', v, pose)
        twist = TwistStamped()
        twist.header.frame_id = 'catheter'
        _stamp(t_ns, twist.header.stamp)
        a, b = twist.twist.linear, twist.twist.angular
        a.x, a.y, a.z, b.x, b.y, b.z = v[:6]
        assert check('twist', v[:6], twist)
        wrench = WrenchStamped()
        wrench.header.frame_id = 'catheter'
        _stamp(t_ns, wrench.header.stamp)
        a, b = wrench.wrench.force, wrench.wrench.torque
        a.x, a.y, a.z, b.x, b.y, b.z = v[:6]
        assert check('wrench', v[:6], wrench)
        joints = JointState(name=['magnet_1', 'magnet_2'], position=[v[0], v[0]],
                            velocity=[v[1], v[1]], effort=[v[2], v[3]])
        _stamp(t_ns, joints.header.stamp)  # empty frame id
        assert check('joints', (v[0], v[0], v[1], v[1], v[2], v[3]), joints)
        assert check('float64', v[:1], Float64(data=v[0]), 0)


def test_a_template_refuses_a_layout_it_cannot_place():
    try:
        CdrTemplate(Float64(), lambda m, v: None, 1, stamped=False)
    except ValueError as exc:
        assert 'cannot place' in str(exc)
    else:
        raise AssertionError('expected ValueError')
