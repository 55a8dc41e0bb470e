"""The rig table (clot_ros.ros.topics.RIG_TOPICS) against the rig sim_node builds.

Every publisher of the running rig is in the table, under its node, with the table's QoS; every
periodic topic's log holds the table's rate (real rclpy, real DDS, the log read with mcap).
"""

from pathlib import Path

from mcap.reader import make_reader
import pytest
from ros_domains import reserve_domain
from ros_rig import Rig

from clot_ros.nodes import sim_node
from clot_ros.ros import qos, topics
from clot_ros.ros.tf import TF_STATIC_QOS

pytestmark = pytest.mark.ros

DOMAIN = reserve_domain()
DURATION_S = 2.0
NOT_RIG_TOPICS = (topics.PARAMETER_EVENTS, '/rosout')


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    """Run the whole rig for 2 s (controller seeking); yield its publishers and its log."""
    out = tmp_path_factory.mktemp('table')
    rig = Rig(DOMAIN, args=['--ros-args', '-p', f'output_dir:={out}', '-p',
                            f'duration_s:={DURATION_S}', '-p', 'real_time_factor:=0.0',
                            '-p', 'control_mode:=seek'])
    try:
        nodes = sim_node.build(rig.context)
        for node in nodes:
            rig.add(node)
        robot = sim_node.robot_of(nodes)
        assert rig.spin_until(robot.finished_future.done, timeout_s=240.0)
        rig.spin_until(lambda: False, timeout_s=0.5)  # the last messages arrive
        recorder = sim_node.recorder_of(nodes)
        publishers = {node.get_name(): [(rig_topic(p.topic_name), p.qos_profile)
                                        for p in node.publishers] for node in nodes}
        recorder.close()
        yield publishers, recorder.log_path
    finally:
        rig.close()


def rig_topic(name: str) -> str:
    return topics.rig_name(name, '/')


def _key(profile):
    return profile.reliability, profile.durability, profile.history, profile.depth


def test_every_publisher_is_in_the_table_with_its_qos(run):
    publishers, _ = run
    for node, found in publishers.items():
        for name, profile in found:
            if name in NOT_RIG_TOPICS:
                continue
            assert name in topics.TOPICS, f'{node} publishes {name}: not in the rig table'
            spec = topics.TOPICS[name]
            assert node in spec.publishers, f'{node} publishes {name}: table says {spec}'
            expected = TF_STATIC_QOS if name == topics.TF_STATIC else qos.of(name)
            assert _key(profile) == _key(expected), (node, name)


def test_every_publisher_of_the_table_publishes(run):
    publishers, _ = run
    # Off in this run: the bridge (no foxglove_port), the protocol node (no protocol).
    optional = {'foxglove_bridge', 'protocol'}
    for spec in topics.RIG_TOPICS:
        for node in set(spec.publishers) - optional:
            assert spec.name in {n for n, _ in publishers.get(node, [])}, (node, spec.name)


def test_the_log_holds_each_periodic_topic_at_the_tables_rate(run):
    _, log_path = run
    with open(log_path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.statistics is not None
    counts = {summary.channels[cid].topic: n
              for cid, n in summary.statistics.channel_message_counts.items()}
    checked = 0
    for spec in topics.RIG_TOPICS:
        if spec.every_ticks is None or len(spec.publishers) != 1:
            continue
        expected = DURATION_S * spec.rate_hz + 1  # ticks 0 .. duration, both ends
        if spec.name == topics.MAGNETS_FREQUENCY:  # also at each change of set point
            assert counts[spec.name] >= expected - 1, spec.name
        elif spec.name in (topics.CLOT_SHAPE, topics.RIG_MARKERS):  # and once when latched
            assert expected - 1 <= counts[spec.name] <= expected + 1, spec.name
        else:
            assert abs(counts[spec.name] - expected) <= 1, (spec.name, counts[spec.name])
        checked += 1
    assert checked >= 12


@pytest.mark.parametrize('kind', topics.QOS_KINDS)
def test_each_qos_kind_is_the_profile_the_docs_state(kind):
    profile = qos.PROFILES[kind]
    durability = 'transient local' if profile.durability.name == 'TRANSIENT_LOCAL' else 'volatile'
    assert topics.QOS_TEXT[kind] == f'reliable, {durability}, depth {profile.depth}'
    assert profile.reliability.name == 'RELIABLE'


def test_docs_topics_md_is_generated_from_the_table():
    page = (Path(__file__).parents[2] / 'docs' / 'topics.md').read_text()
    assert page == topics.reference_markdown(), (
        'docs/topics.md differs from the rig table: '
        'python -m clot_ros.ros.topics > docs/topics.md')
