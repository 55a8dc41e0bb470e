"""The Foxglove layout (config/foxglove_layout.json), for a live connection and for a log.

Valid, every panel placed, it shows what issue 14 asks for, and every topic and message path
it names exists, live and in a log.

Live: the topic is a channel of foxglove_bridge (:func:`clot_ros.ros.foxglove.bridge_topics`).
Log: the recorder records it by default (``RIG_TOPIC_TYPES``), except the topics named in
``LIVE_ONLY`` (the top camera and the frequency command: not in the recorder's default
table, so their panels stay empty for a log). A message path's fields must exist in the
topic's ROS message type.
"""

import json
from pathlib import Path
import re

import pytest

from clot_ros.log import msgdefs
from clot_ros.ros import topics
from clot_ros.ros.foxglove import bridge_topics

LAYOUT = Path(__file__).resolve().parents[2] / 'config' / 'foxglove_layout.json'
LIVE_ONLY = {topics.CAMERA_TOP_IMAGE, topics.CAMERA_TOP_INFO, topics.MAGNETS_CMD_FREQUENCY}
TOPIC_KEYS = ('imageTopic', 'calibrationTopic', 'topicToRender')


def _panels(node):
    return [node] if isinstance(node, str) else _panels(node['first']) + _panels(node['second'])


def _layout() -> dict:
    return json.loads(LAYOUT.read_text())


def _of_kind(kind: str) -> list[dict]:
    return [v for k, v in _layout()['configById'].items() if k.startswith(f'{kind}!')]


def _plot_paths() -> list[str]:
    return [p['value'] for v in _of_kind('Plot') for p in v['paths'] if p['enabled']]


def _split_path(path: str) -> tuple[str, list[str]]:
    """Return (topic, fields) of a message path such as ``/clot/volume_mm3.data``."""
    match = re.fullmatch(r'(/[\w/]+)((?:\.\w+)*)', path)
    assert match, f'not a plain message path: {path}'
    return match.group(1), [f for f in match.group(2).split('.') if f]


def _named_topics() -> set[str]:
    named = {_split_path(path)[0] for path in _plot_paths()}
    for panel in _layout()['configById'].values():
        named.update(panel.get('topics', {}))
        named.update(panel['imageMode'].get(k) for k in TOPIC_KEYS
                     if panel.get('imageMode', {}).get(k))
        named.update(panel[k] for k in TOPIC_KEYS if k in panel)
    return named


def test_every_panel_is_placed():
    layout = _layout()
    assert sorted(_panels(layout['layout'])) == sorted(layout['configById'])


def test_layout_shows_what_a_user_watches():
    three_d, = _of_kind('3D')
    assert {topics.RIG_MARKERS, topics.CLOT_SHAPE} <= set(three_d['topics'])
    assert three_d['followTf'] == topics.FRAME_ID  # the fixed frame of /tf and the markers
    images = {(v['imageMode']['imageTopic'], v['imageMode']['calibrationTopic'])
              for v in _of_kind('Image')}
    assert images == {(topics.CAMERA_IMAGE, topics.CAMERA_INFO),
                      (topics.CAMERA_TOP_IMAGE, topics.CAMERA_TOP_INFO)}
    plotted = {_split_path(p)[0] for p in _plot_paths()}
    assert {topics.CLOT_VOLUME, topics.CAMERA_VOLUME,  # volume, true and estimated
            topics.CLOT_REMOVAL_RATE, topics.CAMERA_REMOVAL_RATE,  # rates
            topics.MAGNETS_CMD_FREQUENCY, topics.MAGNETS_FREQUENCY} <= plotted  # set, actual
    diagnostics, = _of_kind('DiagnosticSummary')
    assert diagnostics['topicToRender'] == topics.DIAGNOSTICS


def test_every_named_topic_exists_live_and_in_a_log():
    named = _named_topics()
    assert len(named) >= 12
    served = bridge_topics()
    assert named <= set(served), named - set(served)
    assert named - LIVE_ONLY <= set(topics.RIG_TOPIC_TYPES), named - set(topics.RIG_TOPIC_TYPES)


@pytest.mark.parametrize('path', _plot_paths())
def test_every_plotted_field_exists(path):
    topic, fields = _split_path(path)
    assert fields, path
    message = msgdefs.message_class(bridge_topics()[topic])()
    for name in fields:
        assert name in message.get_fields_and_field_types(), f'{path}: no field {name}'
        message = getattr(message, name)
    assert isinstance(message, (int, float)), f'{path} is not a number'
