"""Compiled time loop of the rig: robot dynamics, wall contact, fretting, clot front (numba).

One call of :func:`run_steps` advances the whole state by ``n_steps`` fixed steps. Physics per
step (paper eqs. 3-18, docs/model.md):

- overdamped (Stokes) balance, eq. (4): ``K V = F_ext + K_h u_flow``, solved for the robot's
  6-velocity with a 6x6 Cholesky factorisation in the body frame. K is the tail's RFT matrix
  (eq. 6) + the head's translational drag with wall factors (eq. 7) + the head's rotational
  drag (eq. 8) + the one-sided dampers of the wall (eq. 9) and clot (eq. 13) contacts, which
  enter implicitly as resistances ``b g gᵀ`` so that they cannot destabilise the step;
- magnetic force ``(m·∇)B`` and torque ``m × B`` (eq. 3) from a per-position Fourier cache of
  the exact field and gradient (see :func:`refresh_field_cache`);
- gravity and buoyancy at the centres of mass and volume (eq. 5);
- penalty wall contact on four capsule end points (eqs. 9-10);
- clot contact, one of two models (``P_CONTACT_MODEL``, config ``clot.contact_model``):
  ``paper``: tail-tip fretting (eqs. 11-16), :func:`clot_contact`; ``mechanisms`` (physics
  v2, docs/model.md): contact nodes along the helix wire and on the head's face (Winkler
  springs from the clot's modulus, Kelvin-Voigt dampers, Coulomb friction with a
  mixed-lubrication load share) and fretting wear above the clot's strength,
  :func:`node_contact`;
- clot removal (eqs. 17-18) on the front grid, updated every
  ``front_update_interval_steps`` steps (multi-rate; the integral of eq. 17, or the worn
  volume, is accumulated every step, so no removal is lost between updates).

Time integration: Heun's method (explicit trapezoidal rule, 2nd order) for the position and
the quaternion (exponential map with the averaged lab angular velocity, renormalised). Its
stability interval on the real axis equals forward Euler's, its error is second order; the
one-sided dampers are implicit (they enter K). The penalty springs are explicit and must stay
resolved (k / drag well below 1 / dt; the calibration bounds k_bc accordingly); the
mechanisms' clot springs, from its modulus, are soft (k dt / drag <= 0.2 even with every
node in contact; docs/model.md). The step is
``min(1 / (|f| steps_per_revolution), max_time_step_s)``.

Code map of one stage, :func:`rates`: :func:`magnetic_wrench` (eq. 3), :func:`gravity_buoyancy`
(eq. 5), :func:`resistance_matrix` (eqs. 6-8, with :func:`head_drag_lab` and
:func:`wall_factors`), :func:`flow_load` (eq. 4's flow term), :func:`wall_contact` (eqs. 9-10),
:func:`clot_contact` (eqs. 11-16: :func:`tip_penetration`, :func:`clot_damping`,
:func:`spare_torque`, :func:`cut_depth`, :func:`friction_force`) or :func:`node_contact`
(the mechanisms' nodes, with :func:`film_solid_fraction` and :func:`strength_factor`) and
:func:`solve_velocity` (eq. 4). The field at the stage comes from :func:`cached_field`;
:func:`update_front` applies eqs. 17-18.
"""

import math

from numba import njit
import numpy as np

from clot_ros.physics.magnets import pair_field_and_gradient

# ---- parameter vector (float64, N_PARAMS), filled by clot_ros.physics.model ---------------
# One slot per named quantity (SI units), in blocks by mechanism; model.kernel_parameters
# assigns every slot by name exactly once (model.parameter_vector checks it).
# fluid and catheter
P_VISCOSITY = 0              # μ (Pa·s)
P_FLUID_DENSITY = 1          # ρ_f (kg/m³)
P_GRAVITY = 2                # g (m/s²)
P_CATHETER_RADIUS = 3        # R_c (m)
# magnets and the head's moment (eq. 3)
P_MAG_DISTANCE = 4           # magnet centre to axis (m)
P_MAG_RADIUS = 5             # (m)
P_MAG_LENGTH = 6             # (m)
P_MAG_REMANENCE = 7          # (T)
P_USE_DIPOLE = 8             # 1: dipole field, 0: exact cylinder field
P_MOMENT = 9                 # |m| of the head, along body y (A·m²)
# head drag (eqs. 7-8)
P_HEAD_EQ_RADIUS = 10        # radius of the equal-volume sphere (m)
P_HEAD_RADIUS = 11           # (m), also the wall-contact radius of the head's end points
P_HEAD_HALF_LENGTH = 12      # (m), body x of the head's end points
P_UPSILON_X = 13             # shape factors of the translational drag
P_UPSILON_RT = 14
P_INTERACTION_ANGLE = 15     # (rad) r-θ coupling of eq. 7
P_MIN_GAP = 16               # floor of the wall gap in the wall factors (m)
P_WALL_CORRECTIONS = 17      # 0: free space, 1: wall factors on, 2: on, axial one gap-dependent
P_HS_FACTOR = 18             # Haberman-Sayre factor of the axial drag
P_E_X = 19                   # rotational drag of the head, body diagonal (N·m·s), eq. 8
P_E_Y = 20
P_E_Z = 21
# tail geometry
P_TIP_X = 22                 # tail tip, body frame (m)
P_TIP_Y = 23
P_TIP_Z = 24
P_WIRE_RADIUS = 25           # (m)
P_HELIX_RADIUS = 26          # r_h (m)
P_TAIL_ENVELOPE_RADIUS = 27  # helix + wire radius: wall-contact radius of the tail (m)
P_TAIL_START_X = 28          # body x where the tail starts (m)
# mass and volume (eq. 5)
P_MASS = 29                  # (kg)
P_VOLUME = 30                # (m³)
P_COM_X = 31                 # body x of the centre of mass (m)
P_COV_X = 32                 # body x of the centre of volume (m)
# wall contact (eqs. 9-10)
P_WALL_K = 33                # (N/m)
P_WALL_B = 34                # (N·s/m)
# clot contact and fretting (eqs. 11-16; the mechanisms model's slots follow P_LYSIS_SYNERGY)
P_CLOT_ENABLED = 35          # 1: clot present
P_TENSILE = 36               # tensile strength τ (Pa); mechanisms: the wear threshold
P_CLOT_K = 37                # k_bc (N/m)
P_CHI0 = 38                  # χ = χ0 + exp(χ1 Ω), eq. 16
P_CHI1 = 39                  # (s)
P_DAMPING_SCALE = 40         # multiplier of b_bc
P_CUT_CAP = 41               # largest cut depth (m)
# removal (eqs. 17-18)
P_SIGMA = 42                 # ψ(r): width and centre of the radial weight
P_ETA = 43
P_KAPPA = 44                 # removal coefficient κ
P_QUAD_W0 = 45               # .. 48, quadrant weights w_0..w_3 (sum 4)
P_CLOT_BACK_X = 49           # x of the clot's rear face (m)
# numerics
P_FRONT_INTERVAL = 50        # steps between front updates
P_CACHE_TOL = 51             # field-cache radius (m)
P_RATE_TAU = 52              # time constant of the removal-rate EMA (s)
P_STEPOUT_TAU = 53           # time constant of the |Ω_x| EMA (s)
P_HARMONICS = 54             # harmonics K of the field cache
# combined therapy
P_LYSIS_SYNERGY = 55         # γ: lysis of a front cell that is being rubbed is (1 + γ) x
# clot contact model: 0 the paper's tail tip (eqs. 11-16), 1 the mechanisms (physics v2)
P_CONTACT_MODEL = 56
# mechanisms: contact nodes and fretting wear (replace eqs. 11-16, docs/model.md)
P_CLOT_MODULUS = 57          # E* = E / (1 - ν²) of the clot (Pa)
P_RETARDATION_TIME = 58      # Kelvin-Voigt retardation time t_r of the clot (s)
P_FRICTION = 59              # Coulomb friction coefficient μ of solid contact
P_REMOVAL_ENERGY = 60        # specific removal energy ε_r (J/m³): frictional work per volume
P_ROUGHNESS = 61             # RMS roughness σ of the clot surface (m), mixed lubrication
P_SLIP_SPEED = 62            # regularisation speed of the friction direction (m/s)
# mechanisms: rate dependence of the clot's strength (standard linear solid)
P_STRENGTH_RATIO = 63        # β = E1 / E0: strength at fast loading is (1 + β) τ
P_STRENGTH_TIME = 64         # relaxation time t_s of the SLS's Maxwell arm (s)
# mechanisms closure: the head-clot film while rubbing (0: off)
P_RUB_FILM_DRAG = 65         # rotational drag about body x, π μ a_h⁴ / (2 h_eff) (N·m·s)
N_PARAMS = 66
CONTACT_PAPER = 0.0          # values of P_CONTACT_MODEL
CONTACT_MECHANISMS = 1.0

# Goldman, Cox & Brenner (1967): F / (6πμaU) = -(8/15) ln(gap/a) + 0.9588 for a sphere
# translating parallel to a plane wall, gap << a.
GCB_PARALLEL_CONSTANT = 0.9588

# ---- auxiliary state vector (float64, N_AUX) --------------------------------------------
# (S) state the kernel reads back, (B) bookkeeping that only RigState reads, (L) the last
# step's loads, copied by run_steps from rates' ``loads``
A_TIME = 0                   # S  t (s)
A_OMEGA_EMA = 1              # B  smoothed |Ω_x| (rad/s), step-out detection
A_PREV_TIP_DELTA = 2         # S  tail-tip penetration of the last step (m), eq. 13's damper
#                                  (mechanisms: B, the deepest contact node's)
A_PREV_WALL_DELTA = 3        # S  .. 6, wall penetrations of the last step (m), eq. 9's damper
A_CACHE_VALID = 7            # S  1 once the field cache holds coefficients
A_CACHE_P0 = 8               # S  .. 10, position of the field cache (m)
A_LAST_CONTACT_TIME = 11     # B  last t with tip contact (s)
A_VOLUME_M3 = 12             # B  clot volume (m³)
A_RATE_EMA = 13              # B  smoothed removal rate (m³/s)
A_STEP_COUNT = 14            # S  steps so far
A_PENDING_TIME = 15          # S  time since the last front update (s)
A_REMOVAL_INTEGRAL = 16      # S  .. 19, per quadrant (m³/s · s) of eq. 17's integral
#                                  (mechanisms: the worn volume (m³) since the last update)
A_RUBBED_M3 = 20             # B  volume removed by rubbing (m³)
A_LYSED_M3 = 21              # B  volume removed by lysis (m³)
A_FORCE_MAG = 22             # L  .. 24, magnetic force (N)
A_TORQUE_MAG = 25            # L  .. 27, magnetic torque (N·m)
A_FORCE_CONTACT = 28         # L  .. 30, wall + clot contact force (N)
A_TORQUE_CONTACT = 31        # L  .. 33, wall + clot contact torque (N·m)
A_FIELD = 34                 # L  .. 36, B at the robot (T)
A_VELOCITY = 37              # B  .. 39, step-averaged velocity (m/s)
A_OMEGA = 40                 # B  .. 42, step-averaged angular velocity (rad/s)
A_PREV_OMEGA_X = 43          # S  step-averaged body Ω_x (rad/s), read by the fretting
A_CUT_DEPTH = 44             # B  cut depth of the last step (m)
A_ORBIT_INTEGRAL = 45        # B  .. 48, per quadrant: eq. 17's integral since t = 0 (never
#                                  reset; the averaged integrator differences it over an orbit;
#                                  mechanisms: the worn volume (m³))
A_FRONT_MIN = 49             # S  mechanisms: smallest front x (m); nodes behind it skip the lookup
A_STAGE_WEAR = 50            # L  .. 53, mechanisms: the last stage's worn volume rate per
#                                  quadrant (m³/s), rates' output
N_AUX = 54

# ---- the mechanisms model's contact nodes (n_nodes, NODE_COLUMNS) -------------------------
# geometry (model.contact_nodes) and penetration memory, one array so that rates() takes one
NODE_GEOMETRY_COLUMNS = 6    # body x, y, z (m), stiffness per unit E* (m), area (m²), length (m)
NODE_DELTA = 6               # .. 8: penetration (m) of the last step, of stage 1, of stage 2
NODE_COLUMNS = 9

N_WALL_POINTS = 4
FIELD_VALUES = 12  # B (3) and G (9)
# rows of rates' ``loads`` (5, 3), lab frame: what run_steps stores in aux after a step
LOAD_FORCE_MAG = 0
LOAD_TORQUE_MAG = 1
LOAD_FORCE_CONTACT = 2
LOAD_TORQUE_CONTACT = 3
LOAD_FIELD = 4
N_LOADS = 5
# a wrench (F, T) as a float tuple: numba passes it in registers
Wrench = tuple[float, float, float, float, float, float]


@njit(cache=True)
def quat_to_matrix(q: np.ndarray, r: np.ndarray) -> None:
    """Write the rotation matrix (3, 3), body -> lab, of q = (x, y, z, w) into ``r``."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    r[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    r[0, 1] = 2.0 * (x * y - z * w)
    r[0, 2] = 2.0 * (x * z + y * w)
    r[1, 0] = 2.0 * (x * y + z * w)
    r[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    r[1, 2] = 2.0 * (y * z - x * w)
    r[2, 0] = 2.0 * (x * z - y * w)
    r[2, 1] = 2.0 * (y * z + x * w)
    r[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(cache=True)
def quat_rotate_lab(q: np.ndarray, wx: float, wy: float, wz: float, dt: float,
                    out: np.ndarray) -> None:
    """Write exp(ω dt / 2) ⊗ q, renormalised, into ``out`` (ω in the lab frame, rad/s)."""
    wx *= dt
    wy *= dt
    wz *= dt
    angle = math.sqrt(wx * wx + wy * wy + wz * wz)
    if angle > 1e-300:
        s = math.sin(0.5 * angle) / angle
        c = math.cos(0.5 * angle)
    else:
        s = 0.5
        c = 1.0
    ax, ay, az = wx * s, wy * s, wz * s
    x, y, z, w = q[0], q[1], q[2], q[3]
    ox = c * x + ax * w + ay * z - az * y
    oy = c * y - ax * z + ay * w + az * x
    oz = c * z + ax * y - ay * x + az * w
    ow = c * w - ax * x - ay * y - az * z
    norm = math.sqrt(ox * ox + oy * oy + oz * oz + ow * ow)
    out[0] = ox / norm
    out[1] = oy / norm
    out[2] = oz / norm
    out[3] = ow / norm


@njit(cache=True)
def cholesky_solve6(k: np.ndarray, rhs: np.ndarray, low: np.ndarray, x: np.ndarray) -> None:
    """Solve K x = rhs for a symmetric positive-definite (6, 6) K (``low`` is scratch).

    In place is fine: ``low`` may be ``k`` (its lower triangle becomes the factor) and ``x``
    may be ``rhs``.
    """
    n = 6
    for i in range(n):
        for j in range(i + 1):
            s = k[i, j]
            for m in range(j):
                s -= low[i, m] * low[j, m]
            if i == j:
                low[i, i] = math.sqrt(s)
            else:
                low[i, j] = s / low[j, j]
    for i in range(n):
        s = rhs[i]
        for m in range(i):
            s -= low[i, m] * x[m]
        x[i] = s / low[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for m in range(i + 1, n):
            s -= low[m, i] * x[m]
        x[i] = s / low[i, i]


@njit(cache=True)
def refresh_field_cache(px: float, py: float, pz: float, params: np.ndarray,
                        coef: np.ndarray) -> None:
    """Fourier coefficients in φ of the exact field and gradient at one position.

    Fills ``coef`` (2 K + 1, 12): row 0 the mean, rows 2k-1 / 2k the cos kφ / sin kφ
    coefficients of (B, G) at p = (px, py, pz), from 4 K equally spaced magnet angles (the
    field of the rotating magnets is a smooth periodic function of φ; its harmonics fall off
    like (magnet size / distance)^k). The kernel evaluates B(p', φ) ≈ B(p, φ) + G(p, φ)(p' - p)
    while |p' - p| stays below ``field_cache_tolerance_m``.
    """
    n_harm = int(params[P_HARMONICS])
    n_samples = 4 * n_harm
    coef[:, :] = 0.0
    values = np.empty(FIELD_VALUES)
    for n in range(n_samples):
        phi = 2.0 * math.pi * n / n_samples
        b, g = pair_field_and_gradient(px, py, pz, phi, params[P_MAG_DISTANCE],
                                       params[P_MAG_RADIUS], params[P_MAG_LENGTH],
                                       params[P_MAG_REMANENCE], params[P_USE_DIPOLE] > 0.5)
        values[0:3] = b
        for i in range(3):
            for j in range(3):
                values[3 + 3 * i + j] = g[i, j]
        for v in range(FIELD_VALUES):
            coef[0, v] += values[v] / n_samples
        for h in range(1, n_harm + 1):
            c = math.cos(h * phi) * 2.0 / n_samples
            s = math.sin(h * phi) * 2.0 / n_samples
            for v in range(FIELD_VALUES):
                coef[2 * h - 1, v] += values[v] * c
                coef[2 * h, v] += values[v] * s


@njit(cache=True)
def cached_field(px: float, py: float, pz: float, phi: float, params: np.ndarray,
                 coef: np.ndarray, aux: np.ndarray, values: np.ndarray) -> None:
    """Write B (T, values[0:3]) and G (T/m, values[3:12] row-major) at p for angle φ."""
    n_harm = int(params[P_HARMONICS])
    for v in range(FIELD_VALUES):
        values[v] = coef[0, v]
    c1 = math.cos(phi)
    s1 = math.sin(phi)
    ck = c1
    sk = s1
    for h in range(1, n_harm + 1):
        for v in range(FIELD_VALUES):
            values[v] += coef[2 * h - 1, v] * ck + coef[2 * h, v] * sk
        ck, sk = ck * c1 - sk * s1, sk * c1 + ck * s1
    dx = px - aux[A_CACHE_P0]
    dy = py - aux[A_CACHE_P0 + 1]
    dz = pz - aux[A_CACHE_P0 + 2]
    for i in range(3):
        values[i] += values[3 + 3 * i] * dx + values[4 + 3 * i] * dy + values[5 + 3 * i] * dz


@njit(cache=True)
def ring_index(r: float, edges: np.ndarray) -> int:
    n = edges.size - 1
    for i in range(n):
        if r < edges[i + 1]:
            return i
    return n - 1


@njit(cache=True)
def cell_of(y: float, z: float, edges: np.ndarray, n_sectors: int) -> tuple[int, int, int]:
    """Ring, sector and quadrant (0..3, θ from +y toward +z) of the point (y, z)."""
    r = math.sqrt(y * y + z * z)
    theta = math.atan2(z, y)
    if theta < 0.0:
        theta += 2.0 * math.pi
    sector = int(theta / (2.0 * math.pi) * n_sectors)
    if sector >= n_sectors:
        sector = n_sectors - 1
    quadrant = int(theta / (0.5 * math.pi))
    if quadrant > 3:
        quadrant = 3
    return ring_index(r, edges), sector, quadrant


@njit(cache=True)
def _add_point_resistance(k: np.ndarray, b: float, rot: np.ndarray, nx: float, ny: float,
                          nz: float, rx: float, ry: float, rz: float) -> None:
    """Add b g gᵀ to the body-frame K for a damper along lab n acting at lab offset r."""
    g0 = rot[0, 0] * nx + rot[1, 0] * ny + rot[2, 0] * nz
    g1 = rot[0, 1] * nx + rot[1, 1] * ny + rot[2, 1] * nz
    g2 = rot[0, 2] * nx + rot[1, 2] * ny + rot[2, 2] * nz
    sx = rot[0, 0] * rx + rot[1, 0] * ry + rot[2, 0] * rz
    sy = rot[0, 1] * rx + rot[1, 1] * ry + rot[2, 1] * rz
    sz = rot[0, 2] * rx + rot[1, 2] * ry + rot[2, 2] * rz
    g = (g0, g1, g2, sy * g2 - sz * g1, sz * g0 - sx * g2, sx * g1 - sy * g0)
    for i in range(6):
        for j in range(6):
            k[i, j] += b * g[i] * g[j]


# The mechanisms of one stage are inlined into rates at numba-IR level (inline='always'):
# as separate compiled calls they made a step ~9 % slower (call overhead; each array goes as
# 7-9 words). They take arrays one by one, never tuples of arrays or array slices: either
# keeps numba's reference counting (an atomic call per array) in the whole caller (~5 % more).
@njit(cache=True, inline='always')
def magnetic_wrench(field: np.ndarray, rot: np.ndarray, moment: float) -> Wrench:
    """Eq. 3: force (m·∇)B = G m and torque m × B (lab) on the head's moment (body y).

    ``field`` holds B (0:3) and G (3:12, row-major) at the head (see :func:`cached_field`).
    """
    mx, my, mz = rot[0, 1] * moment, rot[1, 1] * moment, rot[2, 1] * moment
    bx, by, bz = field[0], field[1], field[2]
    return (field[3] * mx + field[4] * my + field[5] * mz,
            field[6] * mx + field[7] * my + field[8] * mz,
            field[9] * mx + field[10] * my + field[11] * mz,
            my * bz - mz * by, mz * bx - mx * bz, mx * by - my * bx)


@njit(cache=True, inline='always')
def gravity_buoyancy(rot: np.ndarray, params: np.ndarray) -> tuple[float, float, float, float]:
    """Eq. 5: weight and buoyancy (lab z, N) and their moment about the head centre (x, y).

    They act at the centres of mass and volume, body offsets (x_com, 0, 0), (x_cov, 0, 0).
    """
    weight = -params[P_MASS] * params[P_GRAVITY]
    buoyancy = params[P_FLUID_DENSITY] * params[P_VOLUME] * params[P_GRAVITY]
    lever = params[P_COM_X] * weight + params[P_COV_X] * buoyancy
    return weight, buoyancy, rot[1, 0] * lever, -rot[0, 0] * lever


@njit(cache=True, inline='always')
def wall_factors(r_radial: float, params: np.ndarray) -> tuple[float, float, float]:
    """Eq. 7's wall factors (axial, radial, azimuthal) of the head at radius ``r_radial``.

    Haberman-Sayre axially, plus lubrication a / gap radially and -(8/15) ln(gap / a)
    azimuthally; 1 each with the wall corrections off. With ``P_WALL_CORRECTIONS`` = 2 the
    axial factor is the larger of Haberman-Sayre's and Goldman-Cox-Brenner's
    -(8/15) ln(gap / a) + 0.9588 (a sphere translating parallel to a plane wall).
    """
    if params[P_WALL_CORRECTIONS] > 0.5:
        gap = max(params[P_CATHETER_RADIUS] - r_radial - params[P_HEAD_RADIUS],
                  params[P_MIN_GAP])
        a_eq = params[P_HEAD_EQ_RADIUS]
        hs = params[P_HS_FACTOR]
        fx_w = hs
        if params[P_WALL_CORRECTIONS] > 1.5:
            fx_w = max(hs, -(8.0 / 15.0) * math.log(gap / a_eq) + GCB_PARALLEL_CONSTANT)
        return (fx_w, hs + a_eq / gap,
                hs + max(0.0, -(8.0 / 15.0) * math.log(gap / a_eq)))
    return 1.0, 1.0, 1.0


@njit(cache=True, inline='always')
def head_drag_lab(py: float, pz: float,
                  params: np.ndarray) -> tuple[float, float, float, float]:
    """Eq. 7, symmetrised: the head's translational drag (D_xx, D_yy, D_zz, D_yz), lab frame.

    Built in (x, e_r, e_θ) at the head centre's radial position (py, pz), with
    e_r = (0, e_ry, e_rz) and e_θ = (0, -e_rz, e_ry).
    """
    r_radial = math.sqrt(py * py + pz * pz)
    if r_radial > 1e-12:
        ery = py / r_radial
        erz = pz / r_radial
    else:
        ery = 1.0
        erz = 0.0
    d0 = 6.0 * math.pi * params[P_VISCOSITY] * params[P_HEAD_EQ_RADIUS]
    fx_w, fr_w, ft_w = wall_factors(r_radial, params)
    d_x = params[P_UPSILON_X] * d0 * fx_w
    d_r = params[P_UPSILON_RT] * d0 * fr_w
    d_t = params[P_UPSILON_RT] * d0 * ft_w
    ca = math.cos(params[P_INTERACTION_ANGLE])
    sa = math.sin(params[P_INTERACTION_ANGLE])
    b_rr = d_r * ca
    b_tt = d_t * ca
    b_rt = 0.5 * (d_r + d_t) * sa
    d_yy = b_rr * ery * ery + b_tt * erz * erz - 2.0 * b_rt * ery * erz
    d_zz = b_rr * erz * erz + b_tt * ery * ery + 2.0 * b_rt * ery * erz
    d_yz = (b_rr - b_tt) * ery * erz + b_rt * (ery * ery - erz * erz)
    return d_x, d_yy, d_zz, d_yz


@njit(cache=True, inline='always')
def resistance_matrix(p: np.ndarray, rot: np.ndarray, params: np.ndarray, k_tail: np.ndarray,
                      k_body: np.ndarray) -> None:
    """Eqs. 6-8: write K = K_tail + Rᵀ D_head R + E_head (body frame, head centre) to k_body."""
    for i in range(6):
        for j in range(6):
            k_body[i, j] = k_tail[i, j]
    d_x, d_yy, d_zz, d_yz = head_drag_lab(p[1], p[2], params)
    for i in range(3):
        for j in range(i, 3):
            val = (rot[0, i] * d_x * rot[0, j]
                   + rot[1, i] * (d_yy * rot[1, j] + d_yz * rot[2, j])
                   + rot[2, i] * (d_yz * rot[1, j] + d_zz * rot[2, j]))
            k_body[i, j] += val
            if j != i:
                k_body[j, i] += val
    k_body[3, 3] += params[P_E_X]
    k_body[4, 4] += params[P_E_Y]
    k_body[5, 5] += params[P_E_Z]


@njit(cache=True, inline='always')
def flow_load(p: np.ndarray, rot: np.ndarray, params: np.ndarray, flow_mean_m_per_s: float,
              k_hydro: np.ndarray, rhs: np.ndarray) -> None:
    """Eq. 4's K_h u_flow: write K_h (u_body, 0) to ``rhs``, u the Poiseuille flow (-x).

    ``k_hydro`` is the hydrodynamic K alone (before the contact dampers are added).
    """
    r_radial = math.sqrt(p[1] * p[1] + p[2] * p[2])
    frac = min(r_radial / params[P_CATHETER_RADIUS], 1.0)
    u_flow = -2.0 * flow_mean_m_per_s * (1.0 - frac * frac)
    ub0, ub1, ub2 = rot[0, 0] * u_flow, rot[0, 1] * u_flow, rot[0, 2] * u_flow
    for i in range(6):
        rhs[i] = k_hydro[i, 0] * ub0 + k_hydro[i, 1] * ub1 + k_hydro[i, 2] * ub2


@njit(cache=True, inline='always')
def wall_point(w: int, params: np.ndarray) -> tuple[float, float]:
    """Body x and radius of capsule end point ``w``: head rear, head front, tail start, tip."""
    if w == 0:
        return -params[P_HEAD_HALF_LENGTH], params[P_HEAD_RADIUS]
    if w == 1:
        return params[P_HEAD_HALF_LENGTH], params[P_HEAD_RADIUS]
    if w == 2:
        return params[P_TAIL_START_X], params[P_TAIL_ENVELOPE_RADIUS]
    return params[P_TIP_X], params[P_TAIL_ENVELOPE_RADIUS]


@njit(cache=True, inline='always')
def wall_contact(p: np.ndarray, rot: np.ndarray, params: np.ndarray, ref_wall: np.ndarray,
                 out_wall: np.ndarray, k_body: np.ndarray, loads: np.ndarray) -> None:
    """Eqs. 9-10: penalty springs and one-sided dampers on the four capsule end points.

    Writes the penetrations (m) to ``out_wall``, adds the springs' force and moment about the
    head centre (lab) to the contact rows of ``loads`` and, where the penetration exceeds
    ``ref_wall`` (it increases), the damper b g gᵀ to ``k_body``.
    """
    rc = params[P_CATHETER_RADIUS]
    py, pz = p[1], p[2]
    ax_x, ax_y, ax_z = rot[0, 0], rot[1, 0], rot[2, 0]
    for w in range(N_WALL_POINTS):
        xb, radius = wall_point(w, params)
        ox, oy, oz = ax_x * xb, ax_y * xb, ax_z * xb
        ey = py + oy
        ez = pz + oz
        re = math.sqrt(ey * ey + ez * ez)
        delta = re + radius - rc
        out_wall[w] = delta
        if delta > 0.0 and re > 1e-12:
            ny = ey / re
            nz = ez / re
            rcx, rcy, rcz = ox, oy + ny * radius, oz + nz * radius
            mag = -params[P_WALL_K] * delta
            fy = mag * ny
            fz = mag * nz
            loads[LOAD_FORCE_CONTACT, 1] += fy
            loads[LOAD_FORCE_CONTACT, 2] += fz
            loads[LOAD_TORQUE_CONTACT, 0] += rcy * fz - rcz * fy
            loads[LOAD_TORQUE_CONTACT, 1] += -rcx * fz
            loads[LOAD_TORQUE_CONTACT, 2] += rcx * fy
            if delta > ref_wall[w]:
                _add_point_resistance(k_body, params[P_WALL_B], rot, 0.0, ny, nz, rcx, rcy, rcz)


@njit(cache=True, inline='always')
def tip_penetration(tip: tuple[float, float, float], params: np.ndarray, front: np.ndarray,
                    edges: np.ndarray) -> tuple[float, int]:
    """Eq. 11: penetration (m) of the tail tip at lab ``tip`` into the front, and its quadrant.

    The penetration is -1 where the tip's cell holds no clot any more.
    """
    ring, sector, quadrant = cell_of(tip[1], tip[2], edges, front.shape[1])
    x_front = front[ring, sector]
    if x_front < params[P_CLOT_BACK_X]:
        return tip[0] + params[P_WIRE_RADIUS] - x_front, quadrant
    return -1.0, quadrant


@njit(cache=True, inline='always')
def clot_damping(drive_rate: float, params: np.ndarray) -> float:
    """Eq. 16: b_bc = 2 χ sqrt(m k_bc), χ = χ0 + exp(χ1 Ω), Ω the actuation rate (rad/s).

    Ω is the drive's rate, not the instantaneous |Ω_x|: the synchronous robot's mean |Ω_x|
    (its rate swings ~2x within a turn in the elliptic field), and the rate at which a
    slipping robot's forward jerks still strike the clot above step-out.
    """
    chi = params[P_CHI0] + math.exp(params[P_CHI1] * drive_rate)
    b_bc = 2.0 * chi * math.sqrt(params[P_MASS] * params[P_CLOT_K])
    return max(b_bc * params[P_DAMPING_SCALE], 0.0)


@njit(cache=True, inline='always')
def spare_torque(rot: np.ndarray, field: np.ndarray, params: np.ndarray, drag_xx: float,
                 omega_x: float) -> float:
    """Eq. 12's torque (N·m) about body x: m |B_⊥| minus the cost |K_xx Ω_x| of turning."""
    bx, by, bz = field[0], field[1], field[2]
    b_body_y = rot[0, 1] * bx + rot[1, 1] * by + rot[2, 1] * bz
    b_body_z = rot[0, 2] * bx + rot[1, 2] * by + rot[2, 2] * bz
    available = params[P_MOMENT] * math.sqrt(b_body_y * b_body_y + b_body_z * b_body_z)
    return available - abs(drag_xx * omega_x)


@njit(cache=True, inline='always')
def cut_depth(tip_delta: float, spare: float, b_bc: float, drive_rate: float,
              params: np.ndarray) -> float:
    """Eq. 12 (r read as τ): depth (m) cut by the ``spare`` torque, capped at r_t / 2.

    Of the penetration only the Kelvin-Voigt clot's spring share k / |k + i b Ω| is cut (the
    clot is loaded once per turn; "penetration decreases as spring behaviour becomes
    negligible", paper III).
    """
    if spare > 0.0:
        cap = 2.0 * math.sqrt(spare / (math.pi * params[P_TENSILE] * params[P_HELIX_RADIUS]))
        k_bc = params[P_CLOT_K]
        loss = b_bc * drive_rate
        elastic = k_bc / math.sqrt(k_bc * k_bc + loss * loss)
        return min(tip_delta * elastic, min(cap, params[P_CUT_CAP]))
    return 0.0


@njit(cache=True, inline='always')
def friction_force(rot: np.ndarray, params: np.ndarray, cut: float, omega_x: float,
                   rho_tip: float) -> tuple[float, float, float]:
    """Eqs. 14-15: the tangential force π τ δ² (lab, N) at the tip, opposing its turn."""
    magnitude = math.pi * params[P_TENSILE] * cut * cut
    sign = 1.0 if omega_x > 0.0 else -1.0
    sb_y = -params[P_TIP_Z] / rho_tip * (-sign * magnitude)
    sb_z = params[P_TIP_Y] / rho_tip * (-sign * magnitude)
    return (rot[0, 1] * sb_y + rot[0, 2] * sb_z,
            rot[1, 1] * sb_y + rot[1, 2] * sb_z,
            rot[2, 1] * sb_y + rot[2, 2] * sb_z)


@njit(cache=True, inline='always')
def clot_contact(p: np.ndarray, rot: np.ndarray, params: np.ndarray, field: np.ndarray,
                 front: np.ndarray, edges: np.ndarray, ref_tip: float, omega_x: float,
                 drive_rate: float, k_body: np.ndarray,
                 loads: np.ndarray) -> tuple[float, float, int]:
    """Eqs. 11-16: the tail tip on the clot front; returns (penetration, cut depth, quadrant).

    Adds the clot spring (along -x, eq. 13) and the fretting force (eqs. 14-15) with their
    moments about the head centre (lab) to the contact rows of ``loads``, and the damper b_bc
    (eq. 13, while the penetration exceeds ``ref_tip``) to ``k_body``. ``front`` and
    ``edges`` are the clot grid, ``omega_x`` the previous step's body Ω_x and ``drive_rate``
    the magnets' |ω|.
    """
    if params[P_CLOT_ENABLED] <= 0.5:
        return -1.0, 0.0, 0
    tbx, tby, tbz = params[P_TIP_X], params[P_TIP_Y], params[P_TIP_Z]
    trx = rot[0, 0] * tbx + rot[0, 1] * tby + rot[0, 2] * tbz
    try_ = rot[1, 0] * tbx + rot[1, 1] * tby + rot[1, 2] * tbz
    trz = rot[2, 0] * tbx + rot[2, 1] * tby + rot[2, 2] * tbz
    tip = (p[0] + trx, p[1] + try_, p[2] + trz)
    tip_delta, quadrant = tip_penetration(tip, params, front, edges)
    if not tip_delta > 0.0:
        return tip_delta, 0.0, quadrant
    b_bc = clot_damping(drive_rate, params)
    spare = spare_torque(rot, field, params, k_body[3, 3], omega_x)
    cut = cut_depth(tip_delta, spare, b_bc, drive_rate, params)
    fnx = -params[P_CLOT_K] * tip_delta
    loads[LOAD_FORCE_CONTACT, 0] += fnx
    loads[LOAD_TORQUE_CONTACT, 1] += trz * fnx
    loads[LOAD_TORQUE_CONTACT, 2] += -try_ * fnx
    rho_tip = math.sqrt(tby * tby + tbz * tbz)
    if cut > 0.0 and rho_tip > 0.0 and omega_x != 0.0:
        ftx, fty, ftz = friction_force(rot, params, cut, omega_x, rho_tip)
        loads[LOAD_FORCE_CONTACT, 0] += ftx
        loads[LOAD_FORCE_CONTACT, 1] += fty
        loads[LOAD_FORCE_CONTACT, 2] += ftz
        loads[LOAD_TORQUE_CONTACT, 0] += try_ * ftz - trz * fty
        loads[LOAD_TORQUE_CONTACT, 1] += trz * ftx - trx * ftz
        loads[LOAD_TORQUE_CONTACT, 2] += trx * fty - try_ * ftx
    if tip_delta > ref_tip and b_bc > 0.0:
        _add_point_resistance(k_body, b_bc, rot, 1.0, 0.0, 0.0, trx, try_, trz)
    return tip_delta, cut, quadrant


@njit(cache=True, inline='always')
def film_solid_fraction(load_per_length: float, entrainment_m_per_s: float,
                        params: np.ndarray) -> float:
    """Share of a wire node's load carried by solid (asperity) contact: mixed lubrication.

    The viscous medium entrained into the wire-clot contact builds a film of minimum thickness
    h (Hamrock & Jacobson 1984, isoviscous-elastic line contact:
    h / a = 2.922 W^-0.166 U^0.692, W = w / (E' a), U = η u / (E' a), E' = 2 E*, u the
    entrainment speed, a the wire radius); the asperities of the clot (RMS roughness σ) carry
    the Greenwood-Tripp share F_5/2(Λ) / F_5/2(0) of the load, Λ = h / σ, with the usual fit
    F_5/2 ∝ (4 - Λ)^6.804 (zero for Λ >= 4).
    """
    e_red = 2.0 * params[P_CLOT_MODULUS]
    a = params[P_WIRE_RADIUS]
    if entrainment_m_per_s <= 0.0 or load_per_length <= 0.0:
        return 1.0
    w_dimless = load_per_length / (e_red * a)
    u_dimless = params[P_VISCOSITY] * entrainment_m_per_s / (e_red * a)
    # powers as exp/log: one exp and two logs instead of two pow
    film = a * 2.922 * math.exp(0.692 * math.log(u_dimless) - 0.166 * math.log(w_dimless))
    lam = film / params[P_ROUGHNESS]
    if lam >= 4.0:
        return 0.0
    return math.exp(6.804 * math.log1p(-0.25 * lam))


@njit(cache=True, inline='always')
def strength_factor(speed: float, length: float, area: float, params: np.ndarray) -> float:
    """Rate dependence of the clot's strength: τ_eff / τ = 1 + β (1 - e^-x) / x.

    A standard linear solid (relaxed modulus E0, Maxwell arm E1 = β E0 with relaxation time
    t_s) strained to its failure strain ε_f at a constant rate over the time ℓ / v that a
    point of the clot spends under the sliding wire (ℓ the contact width: the wire diameter,
    or the side of a head-face node's area) fails at ε_f (E0 + E1 (1 - e^-x) / x),
    x = ℓ / (v t_s): the quasi-static strength τ = ε_f E0 when slowly loaded, (1 + β) τ when
    loaded much faster than t_s.
    """
    beta = params[P_STRENGTH_RATIO]
    if beta <= 0.0 or speed <= 0.0:
        return 1.0
    width = 2.0 * params[P_WIRE_RADIUS] if length > 0.0 else math.sqrt(area)
    x = width / (speed * params[P_STRENGTH_TIME])
    if x < 1e-6:
        return 1.0 + beta
    return 1.0 + beta * (1.0 - math.exp(-x)) / x


@njit(cache=True)
def node_contact(p: np.ndarray, rot: np.ndarray, params: np.ndarray, front: np.ndarray,
                 edges: np.ndarray, nodes: np.ndarray, stage: int, aux: np.ndarray,
                 k_body: np.ndarray, loads: np.ndarray) -> float:
    """Mechanisms model: press the helix wire's and head face's contact nodes on the clot.

    Node i (``nodes`` row, NODE_COLUMNS: body x, y, z, stiffness per unit E* (m), contact
    area (m²), wire length (m, 0 for head-face nodes), then its penetrations) penetrates
    δ_i = x_i + a - x_front(cell of node i) (a = wire radius; head-face nodes use a = 0).
    Stage ``stage`` (1 or 2 of the step) compares with column NODE_DELTA + stage - 1 (the
    previous step's or stage 1's penetration) and writes column NODE_DELTA + stage. Per node
    in contact:

    - normal force -k_i δ_i along x (Winkler foundation, k_i = E* c_i) and, while δ_i grows
      (beyond the compared penetration), the Kelvin-Voigt damper k_i t_r along x
      (implicit in ``k_body``);
    - Coulomb friction μ φ_s k_i δ_i against the node's sliding velocity in the front's
      plane (the previous step's velocity, ``aux`` A_VELOCITY and A_OMEGA, regularised at
      ``P_SLIP_SPEED``), φ_s the solid
      share of the load (:func:`film_solid_fraction`);
    - while any node is in contact, the rubbing film's rotational drag ``P_RUB_FILM_DRAG``
      about body x (the medium sheared between the head's face and the clot; 0: off);
    - fretting wear: the frictional power above the clot's strength,
      (μ φ_s f_n - τ_eff A_i)₊ |v_t|, removes clot at the specific removal energy ε_r
      (J/m³), booked to the quadrant of the node's cell in ``aux`` A_STAGE_WEAR (m³/s,
      overwritten); τ_eff is the rate-dependent strength (:func:`strength_factor`).

    Nodes at or behind the front's smallest x (``aux`` A_FRONT_MIN) skip the cell lookup.
    Writes the penetrations (-1: no clot there) and returns the largest.
    """
    n_nodes = nodes.shape[0]
    ref = NODE_DELTA + stage - 1
    out = NODE_DELTA + stage
    for qd in range(4):
        aux[A_STAGE_WEAR + qd] = 0.0
    deepest = -1.0
    if params[P_CLOT_ENABLED] <= 0.5:
        for i in range(n_nodes):
            nodes[i, out] = -1.0
        return deepest
    a_wire = params[P_WIRE_RADIUS]
    modulus = params[P_CLOT_MODULUS]
    mu = params[P_FRICTION]
    tau = params[P_TENSILE]
    slip = params[P_SLIP_SPEED]
    back_x = params[P_CLOT_BACK_X]
    front_min = aux[A_FRONT_MIN]
    vy, vz = aux[A_VELOCITY + 1], aux[A_VELOCITY + 2]
    wx, wy, wz = aux[A_OMEGA], aux[A_OMEGA + 1], aux[A_OMEGA + 2]
    for i in range(n_nodes):
        bx, by, bz = nodes[i, 0], nodes[i, 1], nodes[i, 2]
        length = nodes[i, 5]
        reach = a_wire if length > 0.0 else 0.0
        rx = rot[0, 0] * bx + rot[0, 1] * by + rot[0, 2] * bz
        x_node = p[0] + rx + reach
        if x_node <= front_min:
            nodes[i, out] = -1.0
            continue
        ry = rot[1, 0] * bx + rot[1, 1] * by + rot[1, 2] * bz
        rz = rot[2, 0] * bx + rot[2, 1] * by + rot[2, 2] * bz
        ring, sector, quadrant = cell_of(p[1] + ry, p[2] + rz, edges, front.shape[1])
        x_front = front[ring, sector]
        if x_front >= back_x:
            nodes[i, out] = -1.0
            continue
        delta = x_node - x_front
        nodes[i, out] = delta
        if delta > deepest:
            deepest = delta
        if delta <= 0.0:
            continue
        k_node = modulus * nodes[i, 3]
        fn = k_node * delta
        # sliding velocity of the node in the front's plane (y, z): V + Ω × r
        sy = vy + wz * rx - wx * rz
        sz = vz + wx * ry - wy * rx
        speed = math.sqrt(sy * sy + sz * sz)
        solid = 1.0
        if length > 0.0:
            solid = film_solid_fraction(fn / length, 0.5 * speed, params)
        friction = mu * solid * fn
        scale = friction / math.sqrt(speed * speed + slip * slip)
        fy = -scale * sy
        fz = -scale * sz
        loads[LOAD_FORCE_CONTACT, 0] -= fn
        loads[LOAD_FORCE_CONTACT, 1] += fy
        loads[LOAD_FORCE_CONTACT, 2] += fz
        loads[LOAD_TORQUE_CONTACT, 0] += ry * fz - rz * fy
        loads[LOAD_TORQUE_CONTACT, 1] += rz * (-fn) - rx * fz
        loads[LOAD_TORQUE_CONTACT, 2] += rx * fy - ry * (-fn)
        if delta > nodes[i, ref]:
            _add_point_resistance(k_body, k_node * params[P_RETARDATION_TIME], rot, 1.0, 0.0,
                                  0.0, rx, ry, rz)
        excess = friction - tau * strength_factor(speed, length, nodes[i, 4], params) * nodes[i, 4]
        if excess > 0.0:
            aux[A_STAGE_WEAR + quadrant] += excess * speed / params[P_REMOVAL_ENERGY]
    if deepest > 0.0:  # rubbing: the head-clot film resists the turn (implicit, in K)
        k_body[3, 3] += params[P_RUB_FILM_DRAG]
    return deepest


@njit(cache=True, inline='always')
def solve_velocity(rot: np.ndarray, k_body: np.ndarray, rhs: np.ndarray, wrench: Wrench,
                   out_v: np.ndarray) -> float:
    """Eq. 4: solve K V = rhs + Rᵀ (F, T) in the body frame; lab V into ``out_v``.

    ``wrench`` is the external force and torque (lab, about the head centre). The Cholesky
    factorisation and the solution overwrite ``k_body`` and ``rhs``; returns body Ω_x.
    """
    fx, fy, fz, tx, ty, tz = wrench
    for i in range(3):
        rhs[i] += rot[0, i] * fx + rot[1, i] * fy + rot[2, i] * fz
        rhs[3 + i] += rot[0, i] * tx + rot[1, i] * ty + rot[2, i] * tz
    cholesky_solve6(k_body, rhs, k_body, rhs)
    for i in range(3):
        out_v[i] = rot[i, 0] * rhs[0] + rot[i, 1] * rhs[1] + rot[i, 2] * rhs[2]
        out_v[3 + i] = rot[i, 0] * rhs[3] + rot[i, 1] * rhs[4] + rot[i, 2] * rhs[5]
    return rhs[3]


@njit(cache=True)
def rates(p: np.ndarray, rot: np.ndarray, field: np.ndarray, flow_mean_m_per_s: float,
          drive_rate: float, omega_x_prev: float, params: np.ndarray, k_tail: np.ndarray,
          front: np.ndarray, edges: np.ndarray, ref_wall: np.ndarray, ref_tip: float,
          k_body: np.ndarray, rhs: np.ndarray, out_v: np.ndarray, out_wall: np.ndarray,
          loads: np.ndarray, nodes: np.ndarray, stage: int,
          aux: np.ndarray) -> tuple[float, float, float, int]:
    """Eq. 4 at one stage: the robot's lab velocity and angular velocity, into ``out_v`` (6,).

    Pose: head centre ``p`` (m) and rotation ``rot`` (body -> lab, :func:`quat_to_matrix`);
    ``field`` (12,) B and G there (:func:`cached_field`). Inputs: mean flow (m/s), the
    magnets' |ω| (rad/s) and the previous step's body Ω_x (rad/s). Contact memory: the
    previous penetrations ``ref_wall`` (4,), ``ref_tip`` (m) that decide whether the one-sided
    dampers act; the new wall penetrations go to ``out_wall``. ``k_body`` (6, 6) and ``rhs``
    (6,) hold the linear system (overwritten); ``loads`` (N_LOADS, 3) receives the LOAD_*
    rows. Returns (tip penetration (m), cut depth (m), body Ω_x (rad/s), tip quadrant).

    The mechanisms model (``P_CONTACT_MODEL``) uses the contact nodes instead of the tail tip:
    ``nodes`` (n_nodes, NODE_COLUMNS, geometry and penetrations of the Heun ``stage`` 1 or 2,
    see :func:`node_contact`; (0, NODE_COLUMNS) for the paper's model); it reads the previous
    step's velocity and the front's smallest x from ``aux`` and writes the stage's worn
    volume rate per quadrant to ``aux`` A_STAGE_WEAR. It returns (deepest node penetration
    (m), 0, body Ω_x (rad/s), 0); ``drive_rate``, ``omega_x_prev`` and ``ref_tip`` are the
    paper model's only. (Few arrays on purpose: each array argument costs the paper model's
    call too.)
    """
    fmx, fmy, fmz, tmx, tmy, tmz = magnetic_wrench(field, rot, params[P_MOMENT])
    weight, buoyancy, tgx, tgy = gravity_buoyancy(rot, params)
    resistance_matrix(p, rot, params, k_tail, k_body)
    flow_load(p, rot, params, flow_mean_m_per_s, k_body, rhs)
    for i in range(3):
        loads[LOAD_FORCE_CONTACT, i] = 0.0
        loads[LOAD_TORQUE_CONTACT, i] = 0.0
    wall_contact(p, rot, params, ref_wall, out_wall, k_body, loads)
    if params[P_CONTACT_MODEL] == CONTACT_MECHANISMS:
        tip_delta = node_contact(p, rot, params, front, edges, nodes, stage, aux, k_body, loads)
        cut, quadrant = 0.0, 0
    else:
        tip_delta, cut, quadrant = clot_contact(p, rot, params, field, front, edges, ref_tip,
                                                omega_x_prev, drive_rate, k_body, loads)
    fc = LOAD_FORCE_CONTACT
    tc = LOAD_TORQUE_CONTACT
    wrench = (fmx + loads[fc, 0], fmy + loads[fc, 1], fmz + weight + buoyancy + loads[fc, 2],
              tmx + tgx + loads[tc, 0], tmy + tgy + loads[tc, 1], tmz + loads[tc, 2])
    omega_x = solve_velocity(rot, k_body, rhs, wrench, out_v)
    loads[LOAD_FORCE_MAG, 0] = fmx
    loads[LOAD_FORCE_MAG, 1] = fmy
    loads[LOAD_FORCE_MAG, 2] = fmz
    loads[LOAD_TORQUE_MAG, 0] = tmx
    loads[LOAD_TORQUE_MAG, 1] = tmy
    loads[LOAD_TORQUE_MAG, 2] = tmz
    for i in range(3):
        loads[LOAD_FIELD, i] = field[i]
    return tip_delta, cut, omega_x, quadrant


@njit(cache=True, inline='always')
def store_loads(loads: np.ndarray, aux: np.ndarray) -> None:
    """Copy :func:`rates`' ``loads`` to the A_FORCE_MAG .. A_FIELD slots of ``aux``."""
    for i in range(3):
        aux[A_FORCE_MAG + i] = loads[LOAD_FORCE_MAG, i]
        aux[A_TORQUE_MAG + i] = loads[LOAD_TORQUE_MAG, i]
        aux[A_FORCE_CONTACT + i] = loads[LOAD_FORCE_CONTACT, i]
        aux[A_TORQUE_CONTACT + i] = loads[LOAD_TORQUE_CONTACT, i]
        aux[A_FIELD + i] = loads[LOAD_FIELD, i]


@njit(cache=True)
def front_minimum(front: np.ndarray) -> float:
    """Smallest x of the clot front (m)."""
    return float(np.min(front))


@njit(cache=True)
def update_front(front: np.ndarray, back_x: float, areas: np.ndarray, radii: np.ndarray,
                 params: np.ndarray, aux: np.ndarray, lysis_speed_m_per_s: float,
                 elapsed_s: float, diameter_m: float) -> None:
    """Apply the accumulated removal (eqs. 17-18) and lysis to the clot front.

    Cell (i, j) in quadrant q advances by ``4 κ w_q ψ(r_i) I_q / D²`` (eq. 17, I_q the
    integral of r_h δ² |Ω_x| dt while the tip was in quadrant q; the weights w_q sum to 4) and
    by the lysis recession ``u_lys Δt`` if it still holds clot, ``(1 + γ) u_lys Δt`` while it
    is being rubbed (γ = P_LYSIS_SYNERGY, 0: rubbing and lysis add); the front never passes
    the rear face.

    Mechanisms model (``P_CONTACT_MODEL``, volume-conserving): the volume V worn since the
    last update (the sum over the quadrants of the nodes' cells) is spread over the whole
    front with the radial weight ψ(r) of eq. 18 and the quadrant weights w_q (eq. 17's κ
    "handling each quadrant separately"): cell (i, j) in quadrant q advances by
    ``V w_q ψ(r_i) / Σ w ψ A`` (the sum over all cells, so that the front loses exactly V),
    with the same lysis.
    """
    n_rings, n_sectors = front.shape
    sigma = params[P_SIGMA]
    mechanisms = params[P_CONTACT_MODEL] == CONTACT_MECHANISMS
    if mechanisms:
        ring_sum = 0.0
        for i in range(n_rings):
            u = 2.0 * radii[i] / diameter_m - params[P_ETA]
            ring_sum += math.exp(-u * u / (2.0 * sigma * sigma)) * areas[i]
        weight_sum = 0.0
        worn = 0.0
        for qd in range(4):
            weight_sum += params[P_QUAD_W0 + qd] * ring_sum * (n_sectors // 4)
            worn += aux[A_REMOVAL_INTEGRAL + qd]
        # the loop below moves a cell by 4 w_q norm ψ(r_i) I_q: with norm = V / Σ w ψ A and
        # I_q = 1/4 in every quadrant that is V w_q ψ(r_i) / Σ w ψ A (the integrals are reset
        # after the loop)
        norm = worn / weight_sum if weight_sum > 0.0 else 0.0
        for qd in range(4):
            aux[A_REMOVAL_INTEGRAL + qd] = 0.25
    else:
        norm = params[P_KAPPA] / (sigma * math.sqrt(2.0 * math.pi)) / (diameter_m * diameter_m)
    removed_total = 0.0
    rubbed_total = 0.0
    for i in range(n_rings):
        u = 2.0 * radii[i] / diameter_m - params[P_ETA]
        psi = norm * math.exp(-u * u / (2.0 * sigma * sigma))
        for j in range(n_sectors):
            if front[i, j] >= back_x:
                continue
            quadrant = (4 * j) // n_sectors
            rub = 4.0 * params[P_QUAD_W0 + quadrant] * psi * aux[A_REMOVAL_INTEGRAL + quadrant]
            lys = lysis_speed_m_per_s * elapsed_s
            if rub > 0.0:
                lys *= 1.0 + params[P_LYSIS_SYNERGY]
            new = min(front[i, j] + rub + lys, back_x)
            moved = new - front[i, j]
            removed = moved * areas[i]
            removed_total += removed
            if rub + lys > 0.0:
                rubbed_total += removed * rub / (rub + lys)
            front[i, j] = new
    for qd in range(4):
        aux[A_REMOVAL_INTEGRAL + qd] = 0.0
    aux[A_VOLUME_M3] -= removed_total
    aux[A_RUBBED_M3] += rubbed_total
    aux[A_LYSED_M3] += removed_total - rubbed_total
    if mechanisms:
        aux[A_FRONT_MIN] = front_minimum(front)
    if elapsed_s > 0.0:
        rate = -removed_total / elapsed_s
        alpha = 1.0 - math.exp(-elapsed_s / params[P_RATE_TAU])
        aux[A_RATE_EMA] += (rate - aux[A_RATE_EMA]) * alpha


@njit(cache=True)
def run_steps(n_steps: int, dt: float, phi_in: float, omega_in: float, t_in: float,
              flow_mean_m_per_s: float, lysis_speed_m_per_s: float, pose: np.ndarray,
              aux: np.ndarray, params: np.ndarray, k_tail: np.ndarray, coef: np.ndarray,
              front: np.ndarray, edges: np.ndarray, areas: np.ndarray, radii: np.ndarray,
              diameter_m: float, nodes: np.ndarray, trace: np.ndarray,
              trace_every: int) -> None:
    """Advance the rig by ``n_steps`` steps of ``dt`` seconds (state arrays updated in place).

    Parameters
    ----------
    pose : (7,) position (m) and quaternion (x, y, z, w) of the robot, frame catheter.
    aux : (N_AUX,) auxiliary state (see the A_* indices).
    params : (N_PARAMS,) model parameters (see the P_* indices).
    k_tail : (6, 6) tail resistance about the head centre, body frame (N·s/m ... N·m·s).
    coef : (2 K + 1, 12) field cache (see :func:`refresh_field_cache`).
    front : (n_rings, n_sectors) clot front x (m), updated in place.
    edges, areas, radii : ring edges (m), cell areas per ring (m²), ring centre radii (m).
    nodes : (n_nodes, NODE_COLUMNS) the mechanisms model's clot-contact nodes and their
        penetrations (see :func:`node_contact`; column NODE_DELTA, the last step's, updated in
        place); (0, NODE_COLUMNS) for the paper's model.
    trace : (n_trace, 8) optional record [t, x, y, z, vx, vy, vz, tip penetration] every
        ``trace_every`` steps (pass an empty (0, 8) array for none); the mechanisms model
        records the deepest node penetration.
    """
    p = pose[0:3].copy()
    q = pose[3:7].copy()
    p2 = np.empty(3)
    q2 = np.empty(4)
    wall_prev = aux[A_PREV_WALL_DELTA:A_PREV_WALL_DELTA + N_WALL_POINTS].copy()
    wall1 = np.empty(N_WALL_POINTS)
    wall2 = np.empty(N_WALL_POINTS)
    v1 = np.empty(6)
    v2 = np.empty(6)
    rot = np.empty((3, 3))
    field = np.empty(FIELD_VALUES)
    k_body = np.empty((6, 6))
    rhs = np.empty(6)
    loads = np.empty((N_LOADS, 3))
    mechanisms = params[P_CONTACT_MODEL] == CONTACT_MECHANISMS
    n_nodes = nodes.shape[0]
    wear1 = np.zeros(4)
    drive_rate = abs(omega_in)
    interval = int(params[P_FRONT_INTERVAL])
    tol = params[P_CACHE_TOL]
    n_trace = trace.shape[0]
    for step in range(n_steps):
        t = aux[A_TIME]
        phi = phi_in + omega_in * (t - t_in)
        dist = math.sqrt((p[0] - aux[A_CACHE_P0]) ** 2 + (p[1] - aux[A_CACHE_P0 + 1]) ** 2
                         + (p[2] - aux[A_CACHE_P0 + 2]) ** 2)
        if aux[A_CACHE_VALID] < 0.5 or dist > tol:
            refresh_field_cache(p[0], p[1], p[2], params, coef)
            aux[A_CACHE_P0:A_CACHE_P0 + 3] = p
            aux[A_CACHE_VALID] = 1.0
        # Heun: stage 1 at the step's start, stage 2 at the Euler predictor
        omega_x_prev = aux[A_PREV_OMEGA_X]
        quat_to_matrix(q, rot)
        cached_field(p[0], p[1], p[2], phi, params, coef, aux, field)
        tip1, cut1, omega_x1, quadrant1 = rates(
            p, rot, field, flow_mean_m_per_s, drive_rate, omega_x_prev, params, k_tail, front,
            edges, wall_prev, aux[A_PREV_TIP_DELTA], k_body, rhs, v1, wall1, loads, nodes, 1,
            aux)
        if mechanisms:
            for qd in range(4):
                wear1[qd] = aux[A_STAGE_WEAR + qd]
        for i in range(3):
            p2[i] = p[i] + dt * v1[i]
        quat_rotate_lab(q, v1[3], v1[4], v1[5], dt, q2)
        quat_to_matrix(q2, rot)
        cached_field(p2[0], p2[1], p2[2], phi + omega_in * dt, params, coef, aux, field)
        _, cut2, omega_x2, _ = rates(
            p2, rot, field, flow_mean_m_per_s, drive_rate, omega_x_prev, params, k_tail, front,
            edges, wall1, tip1, k_body, rhs, v2, wall2, loads, nodes, 2, aux)
        store_loads(loads, aux)
        for i in range(3):
            p[i] += 0.5 * dt * (v1[i] + v2[i])
        quat_rotate_lab(q, 0.5 * (v1[3] + v2[3]), 0.5 * (v1[4] + v2[4]),
                        0.5 * (v1[5] + v2[5]), dt, q2)
        for i in range(4):
            q[i] = q2[i]
        if mechanisms:
            # worn volume, trapezoidal in time, booked per quadrant of the nodes' cells
            for qd in range(4):
                worn = 0.5 * (wear1[qd] + aux[A_STAGE_WEAR + qd]) * dt
                aux[A_REMOVAL_INTEGRAL + qd] += worn
                aux[A_ORBIT_INTEGRAL + qd] += worn
            for i in range(n_nodes):
                nodes[i, NODE_DELTA] = nodes[i, NODE_DELTA + 1]
        else:
            # eq. 17 integrand r_h δ² |Ω_x|, trapezoidal in time, booked to the tip's quadrant
            integrand = 0.5 * (cut1 ** 2 * abs(omega_x1) + cut2 ** 2 * abs(omega_x2))
            aux[A_REMOVAL_INTEGRAL + quadrant1] += params[P_HELIX_RADIUS] * integrand * dt
            aux[A_ORBIT_INTEGRAL + quadrant1] += params[P_HELIX_RADIUS] * integrand * dt
        for i in range(N_WALL_POINTS):
            aux[A_PREV_WALL_DELTA + i] = wall1[i]
            wall_prev[i] = wall1[i]
        aux[A_PREV_TIP_DELTA] = tip1
        omega_x = 0.5 * (omega_x1 + omega_x2)
        aux[A_PREV_OMEGA_X] = omega_x
        aux[A_OMEGA_EMA] += (abs(omega_x) - aux[A_OMEGA_EMA]) * min(
            1.0, dt / params[P_STEPOUT_TAU])
        aux[A_CUT_DEPTH] = cut1
        if tip1 > 0.0:
            aux[A_LAST_CONTACT_TIME] = t
        aux[A_TIME] = t + dt
        aux[A_PENDING_TIME] += dt
        aux[A_STEP_COUNT] += 1.0
        for i in range(3):
            aux[A_VELOCITY + i] = 0.5 * (v1[i] + v2[i])
            aux[A_OMEGA + i] = 0.5 * (v1[3 + i] + v2[3 + i])
        if int(aux[A_STEP_COUNT]) % interval == 0:
            update_front(front, params[P_CLOT_BACK_X], areas, radii, params, aux,
                         lysis_speed_m_per_s, aux[A_PENDING_TIME], diameter_m)
            aux[A_PENDING_TIME] = 0.0
        if n_trace > 0 and step % trace_every == 0:
            row = step // trace_every
            if row < n_trace:
                trace[row, 0] = aux[A_TIME]
                for i in range(3):
                    trace[row, 1 + i] = p[i]
                    trace[row, 4 + i] = aux[A_VELOCITY + i]
                trace[row, 7] = tip1
    pose[0:3] = p
    pose[3:7] = q
