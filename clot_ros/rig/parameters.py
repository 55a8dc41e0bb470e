"""The ROS parameters of the clot_ros nodes, declared once (settings schema, no rclpy).

One frozen dataclass per node: each field is a parameter of the same name, with its type,
default, unit, range and description (:func:`clot_ros.schema.setting`). The nodes declare them
through :func:`clot_ros.ros.parameters.param_specs`; ``config/params.yaml`` and
``launch/rig.launch.py`` are checked against them (``test/rig/test_parameters.py``), and
docs/parameters.md lists them (generated: ``python -m clot_ros.ros.reference``). The virtual
camera's live with the camera (``clot_ros/camera/config.py``: ``VirtualCameraParameters``,
and the fields of ``CameraConfig`` and ``EstimatorConfig``, defaults ``config/camera.yaml``);
``magnet_distance_m``'s default is the distance of the run's rig file
(:class:`clot_ros.ros.rig_file.RunRig`), whose path every rig-model node declares as
``rig_config``.
"""

from dataclasses import dataclass
from typing import Any

from clot_ros.rig.devices import AGENT_SALINE, AGENTS, FULL_DOSE_IU, SYRINGE_VOLUME_ML
from clot_ros.schema import setting

MAGNET_DISTANCE_RANGE_M = (0.0095, 1.0)  # beyond the magnets' own radius, at most 1 m
COMPRESSIONS = ('none', 'zstd', 'lz4')
SEED_MAX = 2 ** 31 - 1  # as the camera's seed: `-p seed:=N` reaches both nodes of sim_node


def _magnet_distance_m() -> Any:
    return setting(
        'Distance from each magnet centre to the catheter axis (m); the default gives a mean '
        '|B| of 5.5 mT at the origin over one turn (default: magnets.distance_m of the rig file, '
        'rig_config).', unit='m',
        low=MAGNET_DISTANCE_RANGE_M[0], high=MAGNET_DISTANCE_RANGE_M[1], low_open=True,
        read_only=True)


@dataclass(frozen=True, kw_only=True)
class MagnetDriverParameters:
    """``magnet_driver``: the motor controller of the two magnets."""

    frequency_hz: float = setting(
        "Set point of the magnets' rotation frequency (Hz); the sign is the rotation "
        'direction.', default=35.0, unit='Hz', low=-100.0, high=100.0)
    ramp_hz_per_s: float = setting(
        'Ramp rate of the actual frequency toward the set point (Hz/s); 0 = step change.',
        default=20.0, unit='Hz/s', low=0.0, high=1000.0)
    enabled: bool = setting('Motors on; false ramps the magnets down to rest.', default=True)
    magnet_distance_m: float = _magnet_distance_m()


@dataclass(frozen=True, kw_only=True)
class SyringePumpParameters:
    """``syringe_pump``: the dual syringe pump."""

    flow_rate_ml_per_h: float = setting('Set flow rate of the pump (ml/h).', default=10.0,
                                        unit='ml/h', low=0.0, high=500.0)
    agent: str = setting('Fluid in the syringe.', default=AGENT_SALINE, choices=AGENTS)
    running: bool = setting('Pump running; false stops the flow.', default=True)
    syringe_volume_ml: float = setting(
        'Volume of a full syringe (ml); setting it puts in a full syringe.',
        default=SYRINGE_VOLUME_ML, unit='ml', low=0.0, high=60.0, low_open=True)
    dose_iu: float = setting(
        "Streptokinase in a full syringe (IU); the paper's full dose is 1,500,000 IU in "
        '10 ml.', default=FULL_DOSE_IU, unit='IU', low=0.0, high=1e8)


@dataclass(frozen=True, kw_only=True)
class RobotSimParameters:
    """``robot_sim``: the robot and clot simulator; owns ``/clock``."""

    real_time_factor: float = setting(
        'Simulated seconds per wall second; 0 = as fast as possible.', default=1.0,
        low=0.0, high=1e6)
    duration_s: float = setting('Simulated seconds to run, then finish; 0 = until shut down.',
                                default=0.0, unit='s', low=0.0, high=1e7, read_only=True)
    seed: int = setting('Seed of the clot-to-clot variability (read-only).', default=0,
                        low=0, high=SEED_MAX, read_only=True)
    magnet_distance_m: float = _magnet_distance_m()
    input_timeout_s: float = setting(
        'Wall seconds to wait for an input of a tick before going on without it (counted as '
        'a late input on /diagnostics).', default=2.0, unit='s', low=0.001, high=3600.0)
    wait_for: list[str] = setting(
        "Nodes (names in robot_sim's namespace) that must run before the clock starts, e.g. "
        "the launch file's other nodes; unset = start once matched (at most 3 s).",
        default=None, read_only=True)
    wait_for_timeout_s: float = setting(
        'Wall seconds to wait for the wait_for nodes; then robot_sim exits with one line '
        '(exit status 2).', default=60.0, unit='s', low=0.1, high=3600.0, read_only=True)


@dataclass(frozen=True, kw_only=True)
class SimNodeParameters:
    """``sim_node``'s own parameters (node ``/sim_node``): which optional nodes it runs."""

    record: bool = setting('Run the recorder (a run log in output_dir); false = no log.',
                           default=True, read_only=True)
    camera: bool = setting('Run the virtual camera; false = no images and no camera estimates.',
                           default=True, read_only=True)


@dataclass(frozen=True, kw_only=True)
class RecorderParameters:
    """``recorder``: every rig topic to one MCAP file per run (all read-only)."""

    output_dir: str = setting('directory of the run logs (created if missing)',
                              default='runs', read_only=True)
    # Default: every rig topic (clot_ros.ros.topics.RIG_TOPIC_TYPES), given by the node.
    topics: list[str] = setting('topics to record (default: every rig topic)',
                                read_only=True)
    flush_interval_s: float = setting(
        'simulated seconds per chunk: the most a hard kill can lose', default=0.5, unit='s',
        low=0.01, high=10.0, read_only=True)
    compression: str = setting(
        "chunk compression: 'zstd' (the default; rosbag2, Foxglove, mcap and rosbags read it), "
        "'lz4' or 'none' (rosbag2's default)", default='zstd', choices=COMPRESSIONS,
        read_only=True)


@dataclass(frozen=True, kw_only=True)
class ReplayParameters:
    """``replay``: republishes an MCAP log (all read-only)."""

    path: str = setting('MCAP log to replay', default='', read_only=True)
    rate: float = setting('speed factor (0 = as fast as possible)', default=1.0,
                          low=0.0, high=1e6, read_only=True)
    loop: bool = setting('start over at the end', default=False, read_only=True)
    topics: list[str] = setting('topics to replay (unset or empty: all)', default=None,
                                read_only=True)
    start_offset_s: float = setting('skip this much log time from the start (s)',
                                    default=0.0, unit='s', low=0.0, high=1e9, read_only=True)
    clock: bool = setting('publish /clock from log times if the log /clock is not replayed',
                          default=True, read_only=True)
    delay_s: float = setting('wall seconds between advertising and the first message',
                             default=0.5, unit='s', low=0.0, high=60.0, read_only=True)
    follow_clock: bool = setting(
        're-simulation: on each /clock t of a running simulator, publish the messages logged '
        'at or before t (no pacing, no /clock)', default=False, read_only=True)


FOXGLOVE_PORT_OFF = -1  # foxglove_port: no server, no subscriptions (the default)
FOXGLOVE_PORT_ANY = 0  # foxglove_port: a free port, chosen by the system and logged


@dataclass(frozen=True, kw_only=True)
class FoxgloveBridgeParameters:
    """``foxglove_bridge``: the rig's topics on a Foxglove WebSocket server (all read-only)."""

    foxglove_host: str = setting('address the Foxglove WebSocket server binds to',
                                 default='127.0.0.1', read_only=True)
    foxglove_port: int = setting(
        'TCP port of the Foxglove WebSocket server; -1 = off (no server, no subscriptions), '
        '0 = a free port (logged)', default=FOXGLOVE_PORT_OFF, low=FOXGLOVE_PORT_OFF,
        high=65535, read_only=True)
    foxglove_queue_limit: int = setting(
        'messages buffered per client; the oldest message is dropped beyond it (a client '
        'that falls that far behind on control messages is disconnected)', default=1024,
        low=1, high=1_000_000, read_only=True)
    foxglove_client_control: bool = setting(
        'let clients drive the rig: publish commands and set parameters (those of '
        'foxglove_writable). The server cannot check who connects: any local process, and '
        'any web page open in a browser on this machine, can then do it (docs/nodes.md, '
        'foxglove_bridge Security). Off: clients watch and read parameters only', default=False,
        read_only=True)
    foxglove_writable: list[str] = setting(
        'with foxglove_client_control: the command topics clients may publish on and the '
        'parameters (/node.parameter) they may set; unset or empty: the flow and frequency '
        'commands only (no parameter)', default=None, read_only=True)


@dataclass(frozen=True, kw_only=True)
class ProtocolParameters:
    """``protocol``: runs a protocol file against the rig's parameter services."""

    protocol: str = setting(
        "Protocol file (YAML) to run: a path, or the name of one of config/protocols/ (the "
        "paper's Section III protocols, e.g. rubbing_35hz). Empty = none (sim_node; the "
        'protocol executable needs one).', default='', read_only=True)


CONTROL_OFF, CONTROL_SEEK, CONTROL_TRACK = 'off', 'seek', 'track'
CONTROL_MODES = (CONTROL_OFF, CONTROL_SEEK, CONTROL_TRACK)


@dataclass(frozen=True, kw_only=True)
class RateControllerParameters:
    """``rate_controller``: closed-loop rubbing frequency from the camera alone (all live).

    Also the configuration of the pure controller (:class:`clot_ros.control.RateController`)
    that ``clot-ros control`` runs offline. The timing defaults are sized to the camera's
    volume noise (about 0.23 mm³ rms per frame at 10 frames/s, docs/control.md).
    """

    control_mode: str = setting(
        'off: command nothing (no subscriptions); seek: find and hold the frequency of '
        'fastest removal; track: hold target_rate_mm3_per_min below the optimum.',
        default=CONTROL_OFF, choices=CONTROL_MODES)
    target_rate_mm3_per_min: float = setting(
        'Removal rate that track holds (mm3/min, negative = shrinking).', default=-0.4,
        unit='mm3/min', low=-100.0, high=0.0)
    min_frequency_hz: float = setting('Lowest set point the controller commands (Hz).',
                                      default=20.0, unit='Hz', low=0.0, high=100.0)
    max_frequency_hz: float = setting('Highest set point the controller commands (Hz).',
                                      default=50.0, unit='Hz', low=0.0, high=100.0)
    stop_at_volume_ratio: float = setting(
        'Stop rubbing (set point 0 Hz) when the estimated v/v0 reaches this; 0 = never.',
        default=0.0, low=0.0, high=1.0)
    seek_step_hz: float = setting(
        "Step of the seek's climb (Hz).",
        default=3.0, unit='Hz', low=0.05, high=50.0)
    seek_min_step_hz: float = setting(
        "Grid step of the seek's refinement (Hz): the leader's neighbours are this far.",
        default=0.75, unit='Hz', low=0.01, high=50.0)
    seek_budget_s: float = setting(
        'Seek: simulated seconds from engaging by which it converges; the refinement '
        'measures points while the next one ends within it (a seek again from hold: half).',
        default=570.0, unit='s', low=1.0, high=36000.0)
    seek_safe_side_z: float = setting(
        'Seek: converge one grid step (seek_min_step_hz) below the leader unless its pooled '
        'mean is clearly lower, by this many standard errors of the difference (scaled by '
        'the scatter of repeated points); 0 = converge at the leader.', default=2.0,
        low=0.0, high=100.0)
    settle_s: float = setting(
        'Simulated seconds after a set-point change whose camera volumes are not used (the '
        "clot's response and the camera's lag).", default=8.0, unit='s', low=0.0, high=3600.0)
    dwell_s: float = setting(
        'Simulated seconds of camera volumes measured per point at the first step; a '
        'point at step s (track and hold: seek_min_step_hz) measures '
        'dwell_s * sqrt(seek_step_hz / s).', default=25.0, unit='s',
        low=1.0, high=36000.0)
    worse_z: float = setting(
        'A point is worse than the best when its rate is lower by this many standard errors '
        '(of the two slopes) - or, at the finest step, by any amount.', default=2.0,
        low=0.0, high=100.0)
    hold_drop_fraction: float = setting(
        'Converged seek: a measured removal below (1 - this) x the better of the last two '
        'points, clearly (worse_z, scaled by the scatter of repeated points), starts the seek '
        'again from there (a collapse: step-out, lost contact).',
        default=0.3, low=0.0, high=1.0)
    track_gain_hz_per_mm3_per_min: float = setting(
        'Track: set-point change per mm3/min of rate error, per dwell (Hz per mm3/min).',
        default=4.0, unit='Hz/(mm3/min)', low=0.0, high=1000.0)
    track_max_step_hz: float = setting('Track: largest set-point change per dwell (Hz).',
                                       default=2.0, unit='Hz', low=0.0, high=50.0)
    track_tolerance_fraction: float = setting(
        'Track: converged while the measured rate is within this fraction of the target.',
        default=0.15, low=0.0, high=10.0)
    stale_hold_s: float = setting(
        'Simulated seconds without a camera volume before the set point is held (WARN).',
        default=5.0, unit='s', low=0.1, high=36000.0)
    stale_stop_s: float = setting(
        'Simulated seconds without a camera volume before rubbing stops (0 Hz, ERROR).',
        default=30.0, unit='s', low=0.1, high=36000.0)
    update_period_s: float = setting(
        'Simulated seconds between controller updates (and /controller/state messages).',
        default=1.0, unit='s', low=0.02, high=3600.0)
