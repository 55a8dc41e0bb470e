"""The rig simulator: robot dynamics, wall contact, fretting, clot removal and lysis.

:class:`RigSimulation` holds the state and advances it with the compiled kernel
(:func:`clot_ros.physics.kernels.run_steps`). A call of :meth:`RigSimulation.advance` costs
the steps it integrates plus a few tens of microseconds, so the ROS node can call it every
tick. Results depend only on (config, seed, magnet distance, the sequence of inputs and
durations): the step size of each call is fixed by its duration and input frequency.
"""

from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

from clot_ros.physics import kernels as kn
from clot_ros.physics import model
from clot_ros.physics.clot_geometry import ClotShape
from clot_ros.physics.config import RigConfig
from clot_ros.units import MM3_PER_M3, SECONDS_PER_MINUTE

FloatArray = npt.NDArray[np.float64]
TRACE_COLUMNS = 8
# Slack on the step count: a duration that is an exact multiple of the nominal step must not
# round up to one more step because of floating-point noise.
STEP_COUNT_SLACK = 1e-9


@dataclass(frozen=True)
class RigInputs:
    magnet_angle_rad: float              # φ at input_time_s; φ(t) = φ + ω (t - t_in)
    magnet_angular_velocity_rad_per_s: float
    input_time_s: float
    flow_rate_ml_per_h: float
    lytic_concentration_iu_per_ml: float

    def __post_init__(self) -> None:
        for name in ('magnet_angle_rad', 'magnet_angular_velocity_rad_per_s', 'input_time_s',
                     'flow_rate_ml_per_h', 'lytic_concentration_iu_per_ml'):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f'{name} must be finite, got {value!r}')
        if self.flow_rate_ml_per_h < 0.0:
            raise ValueError(f'flow_rate_ml_per_h must be >= 0, got {self.flow_rate_ml_per_h}')
        if self.lytic_concentration_iu_per_ml < 0.0:
            raise ValueError('lytic_concentration_iu_per_ml must be >= 0, got '
                             f'{self.lytic_concentration_iu_per_ml}')

    @classmethod
    def constant(cls, frequency_hz: float, flow_rate_ml_per_h: float = 0.0,
                 lytic_concentration_iu_per_ml: float = 0.0) -> 'RigInputs':
        """Magnets spinning at ``frequency_hz`` from φ = 0 at t = 0."""
        return cls(0.0, 2.0 * math.pi * frequency_hz, 0.0, flow_rate_ml_per_h,
                   lytic_concentration_iu_per_ml)


@dataclass(frozen=True)
class RigState:
    time_s: float
    position_m: FloatArray            # (3,) frame catheter, head centre
    orientation_xyzw: FloatArray      # (4,) body -> catheter
    linear_velocity_m_per_s: FloatArray
    angular_velocity_rad_per_s: FloatArray
    magnetic_force_n: FloatArray
    magnetic_torque_nm: FloatArray
    contact_force_n: FloatArray       # fretting + wall
    contact_torque_nm: FloatArray
    field_at_robot_t: FloatArray
    clot_volume_mm3: float
    removal_rate_mm3_per_min: float   # smoothed, negative = shrinking
    stepped_out: bool
    in_contact: bool


class RigSimulation:
    """The whole rig in one object; see the module docstring."""

    def __init__(self, config: RigConfig, seed: int = 0,
                 magnet_distance_m: float | None = None, clot_enabled: bool = True,
                 clot_sample: model.ClotSample | None = None) -> None:
        self._config = config
        self._sample = model.draw_clot(config, seed) if clot_sample is None else clot_sample
        self._params = model.kernel_parameters(config, self._sample, magnet_distance_m,
                                               clot_enabled)
        self._k_tail = model.tail_resistance_matrix(config)
        c = config.clot
        shape = ClotShape.cylinder(config.catheter.radius_m, c.front_x_m, c.length_m,
                                   c.n_rings, c.n_sectors)
        front = shape.x_front_m.copy()
        roughness = config.variability.front_roughness_m
        if roughness > 0.0:
            rng = np.random.default_rng(self._sample.roughness_seed)
            front += np.abs(rng.normal(0.0, roughness, size=front.shape))
        self._back_x = shape.x_back_m
        self._front = np.minimum(front, self._back_x)
        self._edges = shape.ring_edges_m.copy()
        self._areas = shape.cell_areas_m2()[:, 0].copy()
        self._radii = shape.cell_centres_r_theta()[0].copy()
        self._diameter = config.catheter.inner_diameter_m
        tip_front_x = self._params[kn.P_TIP_X] + self._params[kn.P_WIRE_RADIUS]
        self._pose = np.array([c.front_x_m - config.simulation.initial_gap_m - tip_front_x,
                               0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
        self._aux = np.zeros(kn.N_AUX)
        self._aux[kn.A_VOLUME_M3] = self.clot_shape().volume_mm3() / MM3_PER_M3
        self._aux[kn.A_PREV_TIP_DELTA] = -1.0
        self._aux[kn.A_FRONT_MIN] = float(np.min(self._front))
        geometry = model.contact_nodes(config)  # (0, 6) for the paper's model
        self._nodes = np.full((geometry.shape[0], kn.NODE_COLUMNS), -1.0)
        self._nodes[:, :kn.NODE_GEOMETRY_COLUMNS] = geometry
        self._aux[kn.A_LAST_CONTACT_TIME] = -math.inf
        self._coef = np.zeros((2 * config.simulation.field_harmonics + 1, kn.FIELD_VALUES))
        self._no_trace = np.zeros((0, TRACE_COLUMNS))
        self._started = False
        self._last_inputs = RigInputs(0.0, 0.0, 0.0, 0.0, 0.0)
        self._last_dt = config.simulation.max_time_step_s

    def place_robot(self, position_m: npt.ArrayLike,
                    orientation_xyzw: npt.ArrayLike = (0.0, 0.0, 0.0, 1.0)) -> None:
        """Put the robot (head centre) at ``position_m`` before the first :meth:`advance`."""
        pose = np.concatenate([np.asarray(position_m, dtype=np.float64).reshape(3),
                               np.asarray(orientation_xyzw, dtype=np.float64).reshape(4)])
        if not np.all(np.isfinite(pose)):
            raise ValueError('robot pose must be finite')
        pose[3:] /= np.linalg.norm(pose[3:])
        self._pose = pose
        self._aux[kn.A_CACHE_VALID] = 0.0

    @property
    def config(self) -> RigConfig:
        return self._config

    @property
    def clot_sample(self) -> model.ClotSample:
        return self._sample

    def time_step_s(self, angular_velocity_rad_per_s: float) -> float:
        """Nominal step: steps_per_revolution per turn, at most max_time_step_s."""
        s = self._config.simulation
        frequency = abs(angular_velocity_rad_per_s) / (2.0 * math.pi)
        if frequency <= 0.0:
            return s.max_time_step_s
        return min(s.max_time_step_s, 1.0 / (frequency * s.steps_per_revolution))

    def advance(self, duration_s: float, inputs: RigInputs) -> RigState:
        """Integrate ``duration_s`` seconds of simulated time under ``inputs``."""
        self._run(duration_s, inputs, self._no_trace, 1)
        return self.state

    def advance_traced(self, duration_s: float, inputs: RigInputs,
                       every_steps: int = 1) -> FloatArray:
        """As :meth:`advance`, returning rows [t, x, y, z, vx, vy, vz, tip penetration]."""
        n_steps, _ = self._steps(duration_s, inputs)
        trace = np.full((n_steps // every_steps + 1, TRACE_COLUMNS), np.nan)
        self._run(duration_s, inputs, trace, every_steps)
        return trace[~np.isnan(trace[:, 0])]

    def _steps(self, duration_s: float, inputs: RigInputs) -> tuple[int, float]:
        if not (math.isfinite(duration_s) and duration_s >= 0.0):
            raise ValueError(f'duration_s must be finite and >= 0, got {duration_s!r}')
        nominal = self.time_step_s(inputs.magnet_angular_velocity_rad_per_s)
        n_steps = math.ceil(duration_s / nominal - STEP_COUNT_SLACK)
        if n_steps <= 0:
            return 0, nominal
        return n_steps, duration_s / n_steps

    def _run(self, duration_s: float, inputs: RigInputs, trace: FloatArray,
             every_steps: int) -> None:
        n_steps, dt = self._steps(duration_s, inputs)
        if not self._started:
            self._aux[kn.A_OMEGA_EMA] = abs(inputs.magnet_angular_velocity_rad_per_s)
            self._started = True
        self._last_inputs = inputs
        self._last_dt = dt
        if n_steps == 0:
            return
        flow = model.poiseuille_mean_speed_m_per_s(self._config, inputs.flow_rate_ml_per_h)
        lysis = model.lysis_speed_m_per_s(self._config, inputs.flow_rate_ml_per_h,
                                          inputs.lytic_concentration_iu_per_ml,
                                          self._sample.lysis)
        kn.run_steps(n_steps, dt, inputs.magnet_angle_rad,
                     inputs.magnet_angular_velocity_rad_per_s, inputs.input_time_s, flow, lysis,
                     self._pose, self._aux, self._params, self._k_tail, self._coef,
                     self._front, self._edges, self._areas, self._radii, self._diameter,
                     self._nodes, trace, every_steps)
        if self._aux[kn.A_PENDING_TIME] > 0.0:
            kn.update_front(self._front, self._back_x, self._areas, self._radii, self._params,
                            self._aux, lysis, self._aux[kn.A_PENDING_TIME], self._diameter)
            self._aux[kn.A_PENDING_TIME] = 0.0

    @property
    def state(self) -> RigState:
        a = self._aux
        omega = abs(self._last_inputs.magnet_angular_velocity_rad_per_s)
        s = self._config.simulation
        window = s.steps_per_revolution * self._last_dt
        return RigState(
            time_s=float(a[kn.A_TIME]),
            position_m=self._pose[0:3].copy(),
            orientation_xyzw=self._pose[3:7].copy(),
            linear_velocity_m_per_s=a[kn.A_VELOCITY:kn.A_VELOCITY + 3].copy(),
            angular_velocity_rad_per_s=a[kn.A_OMEGA:kn.A_OMEGA + 3].copy(),
            magnetic_force_n=a[kn.A_FORCE_MAG:kn.A_FORCE_MAG + 3].copy(),
            magnetic_torque_nm=a[kn.A_TORQUE_MAG:kn.A_TORQUE_MAG + 3].copy(),
            contact_force_n=a[kn.A_FORCE_CONTACT:kn.A_FORCE_CONTACT + 3].copy(),
            contact_torque_nm=a[kn.A_TORQUE_CONTACT:kn.A_TORQUE_CONTACT + 3].copy(),
            field_at_robot_t=a[kn.A_FIELD:kn.A_FIELD + 3].copy(),
            clot_volume_mm3=float(a[kn.A_VOLUME_M3] * MM3_PER_M3),
            removal_rate_mm3_per_min=float(a[kn.A_RATE_EMA] * MM3_PER_M3 * SECONDS_PER_MINUTE),
            stepped_out=bool(omega > 0.0 and a[kn.A_OMEGA_EMA] < (1.0 - s.step_out_tolerance)
                             * omega),
            in_contact=bool(a[kn.A_TIME] - a[kn.A_LAST_CONTACT_TIME] <= window))

    def clot_shape(self) -> ClotShape:
        """Return a copy of the clot's current shape (front grid and rear face)."""
        return ClotShape(ring_edges_m=self._edges.copy(), x_front_m=self._front.copy(),
                         x_back_m=float(self._back_x))

    @property
    def wall_penetrations_m(self) -> FloatArray:
        """Penetration of the robot's 4 capsule end points into the wall at the last step (m).

        Negative: clear of the wall. The penalty springs of eqs. 9-10 push on the positive ones.
        """
        return self._aux[kn.A_PREV_WALL_DELTA:kn.A_PREV_WALL_DELTA + kn.N_WALL_POINTS].copy()

    def orbit_totals(self) -> tuple[float, float, FloatArray]:
        """Return (time (s), robot x (m), eq. 17's integral per quadrant since t = 0 (4,)).

        The averaged integrator (:mod:`clot_ros.physics.averaging`) differences two of these
        over an orbit.
        """
        a = self._aux
        return (float(a[kn.A_TIME]), float(self._pose[0]),
                a[kn.A_ORBIT_INTEGRAL:kn.A_ORBIT_INTEGRAL + 4].copy())

    def jump(self, duration_s: float, quadrant_integrals: npt.ArrayLike, drift_m: float,
             inputs: RigInputs) -> None:
        """Advance the clot by ``duration_s`` with a measured orbit average (no dynamics).

        ``quadrant_integrals`` (4,) is eq. 17's integral over the jump, applied to the front
        in one update with the lysis of ``inputs`` (as the kernel's own front updates do);
        the robot moves ``drift_m`` along x (it follows the front) and time advances. Only
        :mod:`clot_ros.physics.averaging` calls it, with whole turns of the magnets, so that
        the field's phase at the robot is the orbit's again.
        """
        if not (math.isfinite(duration_s) and duration_s >= 0.0 and math.isfinite(drift_m)):
            raise ValueError(f'jump of {duration_s!r} s, drift {drift_m!r} m: must be finite')
        integrals = np.asarray(quadrant_integrals, dtype=np.float64).reshape(4)
        a = self._aux
        lysis = model.lysis_speed_m_per_s(self._config, inputs.flow_rate_ml_per_h,
                                          inputs.lytic_concentration_iu_per_ml,
                                          self._sample.lysis)
        a[kn.A_REMOVAL_INTEGRAL:kn.A_REMOVAL_INTEGRAL + 4] = integrals
        a[kn.A_ORBIT_INTEGRAL:kn.A_ORBIT_INTEGRAL + 4] += integrals
        kn.update_front(self._front, self._back_x, self._areas, self._radii, self._params, a,
                        lysis, duration_s, self._diameter)
        in_contact = self.state.in_contact
        a[kn.A_TIME] += duration_s
        if in_contact:
            a[kn.A_LAST_CONTACT_TIME] += duration_s
        self._pose[0] += drift_m
        self._last_inputs = inputs

    @property
    def rubbed_volume_mm3(self) -> float:
        """Volume removed by rubbing so far (mm³)."""
        return float(self._aux[kn.A_RUBBED_M3] * MM3_PER_M3)

    @property
    def lysed_volume_mm3(self) -> float:
        """Volume removed by lysis so far (mm³)."""
        return float(self._aux[kn.A_LYSED_M3] * MM3_PER_M3)
