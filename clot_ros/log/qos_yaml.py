"""QoS profiles as rosbag2 Jazzy (bag metadata v9) writes them in ``offered_qos_profiles``.

A YAML list of dicts with policy names (``keep_last``, ``reliable``, ``transient_local``, ...)
and durations as ``{sec, nsec}``; infinite is ``{sec: 9223372036, nsec: 854775807}``. The
parser also takes rosbag2's older integer form (v8 and before).
"""

from typing import Any

import yaml

INFINITE_NS = 9223372036854775807
_HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
_RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                4: 'best_available'}
_DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
               4: 'best_available'}
_LIVELINESS = {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
               5: 'best_available'}
_DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')


def _duration_ns(value: Any) -> int:
    ns = getattr(value, 'nanoseconds', value)
    return INFINITE_NS if ns is None or ns >= INFINITE_NS else int(ns)


def qos_to_dict(qos: Any) -> dict[str, Any]:
    """Turn an ``rclpy.qos.QoSProfile`` into rosbag2's v9 dict."""
    out: dict[str, Any] = {
        'history': _HISTORY.get(int(qos.history), 'unknown'),
        'depth': int(qos.depth),
        'reliability': _RELIABILITY.get(int(qos.reliability), 'unknown'),
        'durability': _DURABILITY.get(int(qos.durability), 'unknown'),
    }
    for name in _DURATIONS:
        ns = _duration_ns(getattr(qos, name))
        out[name] = {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}
        if name == 'lifespan':
            out['liveliness'] = _LIVELINESS.get(int(qos.liveliness), 'unknown')
    out['avoid_ros_namespace_conventions'] = bool(qos.avoid_ros_namespace_conventions)
    return out


def dump_profiles(profiles: list[Any]) -> str:
    """YAML text of a list of QoS profiles (rclpy profiles or v9 dicts), in rosbag2's layout."""
    dicts = [p if isinstance(p, dict) else qos_to_dict(p) for p in profiles]
    if not dicts:
        return '[]'
    lines = []
    for d in dicts:
        first = True
        for key in ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
                    'liveliness', 'liveliness_lease_duration',
                    'avoid_ros_namespace_conventions'):
            value = d[key]
            lead = '- ' if first else '  '
            first = False
            if isinstance(value, dict):
                lines.append(f'{lead}{key}:')
                lines.append(f'    sec: {int(value["sec"])}')
                lines.append(f'    nsec: {int(value["nsec"])}')
            elif isinstance(value, bool):
                lines.append(f'{lead}{key}: {"true" if value else "false"}')
            else:
                lines.append(f'{lead}{key}: {value}')
    return '\n'.join(lines)


def _policy(value: Any, table: dict[int, str]) -> str:
    if isinstance(value, int) and not isinstance(value, bool):
        return table.get(value, 'unknown')
    return str(value).lower()


def parse_profiles(text: str) -> list[dict[str, Any]]:
    """Parse ``offered_qos_profiles`` (v9 names or older integers) into v9-style dicts."""
    if not text or not text.strip():
        return []
    items = yaml.safe_load(text)
    if not isinstance(items, list):
        raise ValueError('offered_qos_profiles is not a YAML list')
    out = []
    for item in items:
        if not isinstance(item, dict):
            raise ValueError('offered_qos_profiles entry is not a mapping')
        d = {
            'history': _policy(item.get('history', 'unknown'), _HISTORY),
            'depth': int(item.get('depth', 0)),
            'reliability': _policy(item.get('reliability', 'unknown'), _RELIABILITY),
            'durability': _policy(item.get('durability', 'unknown'), _DURABILITY),
            'liveliness': _policy(item.get('liveliness', 'unknown'), _LIVELINESS),
            'avoid_ros_namespace_conventions': bool(
                item.get('avoid_ros_namespace_conventions', False)),
        }
        for name in _DURATIONS:
            value = item.get(name) or {}
            d[name] = {'sec': int(value.get('sec', 9223372036)),
                       'nsec': int(value.get('nsec', 854775807))}
        out.append(d)
    return out


def replay_qos(profiles: list[dict[str, Any]], min_depth: int = 100) -> Any:
    """Return the QoS a player offers for a topic recorded with ``profiles`` (rosbag2's rule).

    Reliable / transient-local only if every recorded publisher offered it; history keep-last
    with at least ``min_depth`` so that replaying fast does not overwrite unsent samples. A
    latched topic keeps the samples of all its recorded publishers together (``/tf_static``:
    robot_sim's and the camera's), so that a late subscriber still gets every one.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliable = bool(profiles) and all(p['reliability'] == 'reliable' for p in profiles)
    latched = bool(profiles) and all(p['durability'] == 'transient_local' for p in profiles)
    depth = max([min_depth] + [p['depth'] for p in profiles])
    if latched:
        # Discovery reports depth 0 ("unknown"): each publisher keeps at least its last one.
        depth = sum(max(1, p['depth']) for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable or not profiles
        else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
