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
- tail-tip fretting (eqs. 11-16) and clot removal (eqs. 17-18) on the front grid, updated
  every ``front_update_interval_steps`` steps (multi-rate; the integral of eq. 17 is
  accumulated every step, so no removal is lost between updates).

Time integration: Heun's method (explicit trapezoidal rule, 2nd order) for the position and
the quaternion (exponential map with the averaged lab angular velocity, renormalised). Its
stability interval on the real axis equals forward Euler's, its error is second order; the
one-sided dampers are implicit (they enter K). The penalty springs are explicit and must stay
resolved (k / drag well below 1 / dt; the calibration bounds k_bc accordingly). The step is
``min(1 / (|f| steps_per_revolution), max_time_step_s)``.
"""

import math

from numba import njit
import numpy as np

from clot_ros.physics.magnets import pair_field_and_gradient

# ---- parameter vector layout (float64), filled by clot_ros.physics.model ----------------
P_VISCOSITY = 0
P_FLUID_DENSITY = 1
P_GRAVITY = 2
P_CATHETER_RADIUS = 3
P_MAG_DISTANCE = 4
P_MAG_RADIUS = 5
P_MAG_LENGTH = 6
P_MAG_REMANENCE = 7
P_USE_DIPOLE = 8
P_MOMENT = 9
P_HEAD_EQ_RADIUS = 10
P_HEAD_RADIUS = 11
P_HEAD_HALF_LENGTH = 12
P_UPSILON_X = 13
P_UPSILON_RT = 14
P_INTERACTION_ANGLE = 15
P_MIN_GAP = 16
P_WALL_CORRECTIONS = 17
P_HS_FACTOR = 18
P_E_X = 19
P_E_Y = 20
P_E_Z = 21
P_TIP_X = 22
P_TIP_Y = 23
P_TIP_Z = 24
P_WIRE_RADIUS = 25
P_HELIX_RADIUS = 26
P_TAIL_ENVELOPE_RADIUS = 27
P_TAIL_START_X = 28
P_MASS = 29
P_VOLUME = 30
P_COM_X = 31
P_COV_X = 32
P_WALL_K = 33
P_WALL_B = 34
P_CLOT_ENABLED = 35
P_TENSILE = 36
P_CLOT_K = 37
P_CHI0 = 38
P_CHI1 = 39
P_DAMPING_SCALE = 40
P_CUT_CAP = 41
P_SIGMA = 42
P_ETA = 43
P_KAPPA = 44
P_QUAD_W0 = 45  # .. 48
P_CLOT_BACK_X = 49
P_FRONT_INTERVAL = 50
P_CACHE_TOL = 51
P_RATE_TAU = 52
P_STEPOUT_TAU = 53
P_HARMONICS = 54
N_PARAMS = 55

# ---- auxiliary state vector layout -------------------------------------------------------
A_TIME = 0
A_OMEGA_EMA = 1
A_PREV_TIP_DELTA = 2
A_PREV_WALL_DELTA = 3  # .. 6
A_CACHE_VALID = 7
A_CACHE_P0 = 8  # .. 10
A_LAST_CONTACT_TIME = 11
A_VOLUME_M3 = 12
A_RATE_EMA = 13
A_STEP_COUNT = 14
A_PENDING_TIME = 15
A_REMOVAL_INTEGRAL = 16  # .. 19, per quadrant (m³/s · s) of eq. 17's integral
A_RUBBED_M3 = 20
A_LYSED_M3 = 21
A_FORCE_MAG = 22  # .. 24
A_TORQUE_MAG = 25  # .. 27
A_FORCE_CONTACT = 28  # .. 30
A_TORQUE_CONTACT = 31  # .. 33
A_FIELD = 34  # .. 36
A_VELOCITY = 37  # .. 39
A_OMEGA = 40  # .. 42
A_PREV_OMEGA_X = 43
A_CUT_DEPTH = 44
N_AUX = 45

N_WALL_POINTS = 4
FIELD_VALUES = 12  # B (3) and G (9)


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
    """Solve K x = rhs for a symmetric positive-definite (6, 6) K (``low`` is scratch)."""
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


@njit(cache=True)
def rates(p: np.ndarray, q: np.ndarray, phi: float, flow_mean_m_per_s: float,
          params: np.ndarray, k_tail: np.ndarray, coef: np.ndarray, aux: np.ndarray,
          front: np.ndarray, edges: np.ndarray, ref_wall: np.ndarray, ref_tip: float,
          out_wall: np.ndarray, info: np.ndarray, record: bool, rot: np.ndarray,
          k_body: np.ndarray, low: np.ndarray, rhs: np.ndarray, sol: np.ndarray,
          values: np.ndarray, out_v: np.ndarray, dt: float, drive_rate: float) -> None:
    """Lab-frame velocity and angular velocity of the robot, ``out_v`` (6,) m/s and rad/s.

    ``ref_wall`` (4,) and ``ref_tip`` are the previous penetrations that decide whether the
    one-sided dampers act (penetration increasing). Writes the new wall penetrations to
    ``out_wall`` and, in ``info``: [tip penetration (m), cut depth (m), body Ω_x (rad/s),
    quadrant of the tip]. With ``record`` the wrench and field are stored in ``aux``.
    ``rot``, ``k_body``, ``low``, ``rhs``, ``sol`` and ``values`` are scratch buffers.
    ``dt`` (s) is the step (unused by the physics; kept for the springs' stability checks).
    ``drive_rate`` (rad/s) is the actuation rate |ω| of the magnets, the rate of χ(Ω).
    """
    quat_to_matrix(q, rot)
    rc = params[P_CATHETER_RADIUS]
    px, py, pz = p[0], p[1], p[2]
    # ---- magnetic (eq. 3): F = (m·∇)B = G m, T = m × B ----------------------------------
    cached_field(px, py, pz, phi, params, coef, aux, values)
    moment = params[P_MOMENT]
    mx, my, mz = rot[0, 1] * moment, rot[1, 1] * moment, rot[2, 1] * moment
    bx, by, bz = values[0], values[1], values[2]
    fmx = values[3] * mx + values[4] * my + values[5] * mz
    fmy = values[6] * mx + values[7] * my + values[8] * mz
    fmz = values[9] * mx + values[10] * my + values[11] * mz
    tmx = my * bz - mz * by
    tmy = mz * bx - mx * bz
    tmz = mx * by - my * bx
    # ---- gravity and buoyancy (eq. 5), at body offsets (x_com, 0, 0), (x_cov, 0, 0) ------
    weight = -params[P_MASS] * params[P_GRAVITY]
    buoyancy = params[P_FLUID_DENSITY] * params[P_VOLUME] * params[P_GRAVITY]
    ax_x, ax_y = rot[0, 0], rot[1, 0]
    lever = params[P_COM_X] * weight + params[P_COV_X] * buoyancy
    fex = fmx
    fey = fmy
    fez = fmz + weight + buoyancy
    tex = tmx + ax_y * lever
    tey = tmy - ax_x * lever
    tez = tmz
    # ---- resistance (eqs. 6-8), body frame ----------------------------------------------
    for i in range(6):
        for j in range(6):
            k_body[i, j] = k_tail[i, j]
    r_radial = math.sqrt(py * py + pz * pz)
    if r_radial > 1e-12:
        ery = py / r_radial
        erz = pz / r_radial
    else:
        ery = 1.0
        erz = 0.0
    d0 = 6.0 * math.pi * params[P_VISCOSITY] * params[P_HEAD_EQ_RADIUS]
    fx_w = 1.0
    fr_w = 1.0
    ft_w = 1.0
    if params[P_WALL_CORRECTIONS] > 0.5:
        gap = max(rc - r_radial - params[P_HEAD_RADIUS], params[P_MIN_GAP])
        a_eq = params[P_HEAD_EQ_RADIUS]
        fx_w = params[P_HS_FACTOR]
        fr_w = fx_w + a_eq / gap
        ft_w = fx_w + max(0.0, -(8.0 / 15.0) * math.log(gap / a_eq))
    d_x = params[P_UPSILON_X] * d0 * fx_w
    d_r = params[P_UPSILON_RT] * d0 * fr_w
    d_t = params[P_UPSILON_RT] * d0 * ft_w
    ca = math.cos(params[P_INTERACTION_ANGLE])
    sa = math.sin(params[P_INTERACTION_ANGLE])
    b_rr = d_r * ca
    b_tt = d_t * ca
    b_rt = 0.5 * (d_r + d_t) * sa
    # lab D in (x, e_r, e_θ): e_r = (0, ery, erz), e_θ = (0, -erz, ery); eq. 7 symmetrised
    d_yy = b_rr * ery * ery + b_tt * erz * erz - 2.0 * b_rt * ery * erz
    d_zz = b_rr * erz * erz + b_tt * ery * ery + 2.0 * b_rt * ery * erz
    d_yz = (b_rr - b_tt) * ery * erz + b_rt * (ery * ery - erz * erz)
    # body D = Rᵀ D_lab R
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
    # Poiseuille flow at the head centre, toward -x; rhs gets K_h (u_body, 0)
    frac = min(r_radial / rc, 1.0)
    u_flow = -2.0 * flow_mean_m_per_s * (1.0 - frac * frac)
    ub0, ub1, ub2 = rot[0, 0] * u_flow, rot[0, 1] * u_flow, rot[0, 2] * u_flow
    for i in range(6):
        rhs[i] = k_body[i, 0] * ub0 + k_body[i, 1] * ub1 + k_body[i, 2] * ub2
    # ---- wall contact (eqs. 9-10) on four capsule end points ----------------------------
    fcx = 0.0
    fcy = 0.0
    fcz = 0.0
    tcx = 0.0
    tcy = 0.0
    tcz = 0.0
    ax_z = rot[2, 0]
    for w in range(N_WALL_POINTS):
        if w == 0:
            xb = -params[P_HEAD_HALF_LENGTH]
            radius = params[P_HEAD_RADIUS]
        elif w == 1:
            xb = params[P_HEAD_HALF_LENGTH]
            radius = params[P_HEAD_RADIUS]
        elif w == 2:
            xb = params[P_TAIL_START_X]
            radius = params[P_TAIL_ENVELOPE_RADIUS]
        else:
            xb = params[P_TIP_X]
            radius = params[P_TAIL_ENVELOPE_RADIUS]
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
            fcy += fy
            fcz += fz
            tcx += rcy * fz - rcz * fy
            tcy += -rcx * fz
            tcz += rcx * fy
            if delta > ref_wall[w]:
                _add_point_resistance(k_body, params[P_WALL_B], rot, 0.0, ny, nz, rcx, rcy, rcz)
    # ---- fretting at the tail tip (eqs. 11-16) ------------------------------------------
    omega_x_prev = aux[A_PREV_OMEGA_X]
    tip_delta = -1.0
    cut = 0.0
    quadrant = 0
    tbx, tby, tbz = params[P_TIP_X], params[P_TIP_Y], params[P_TIP_Z]
    trx = rot[0, 0] * tbx + rot[0, 1] * tby + rot[0, 2] * tbz
    try_ = rot[1, 0] * tbx + rot[1, 1] * tby + rot[1, 2] * tbz
    trz = rot[2, 0] * tbx + rot[2, 1] * tby + rot[2, 2] * tbz
    if params[P_CLOT_ENABLED] > 0.5:
        ring, sector, quadrant = cell_of(py + try_, pz + trz, edges, front.shape[1])
        x_front = front[ring, sector]
        if x_front < params[P_CLOT_BACK_X]:
            tip_delta = px + trx + params[P_WIRE_RADIUS] - x_front
        if tip_delta > 0.0:
            # eq. 16: b_bc = 2 χ sqrt(m_r k_bc), χ = χ0 + exp(χ1 Ω). Ω is the actuation rate:
            # the synchronous robot's mean |Ω_x| (its instantaneous rate swings ~2x within a
            # turn in the elliptic field), and the rate at which a slipping robot's forward
            # jerks still strike the clot above step-out
            spin = drive_rate
            chi = params[P_CHI0] + math.exp(params[P_CHI1] * spin)
            b_bc = 2.0 * chi * math.sqrt(params[P_MASS] * params[P_CLOT_K])
            b_bc = max(b_bc * params[P_DAMPING_SCALE], 0.0)
            rho_tip = math.sqrt(tby * tby + tbz * tbz)
            # eq. 12 (r read as τ): depth the spare torque can cut, capped at r_t / 2. Spare
            # torque = available magnetic torque m |B_⊥| minus the torque that turning at the
            # current rate costs (fluid + clot), about body x.
            b_body_y = rot[0, 1] * bx + rot[1, 1] * by + rot[2, 1] * bz
            b_body_z = rot[0, 2] * bx + rot[1, 2] * by + rot[2, 2] * bz
            available = moment * math.sqrt(b_body_y * b_body_y + b_body_z * b_body_z)
            spare = available - abs(k_body[3, 3] * omega_x_prev)
            if spare > 0.0:
                cap = 2.0 * math.sqrt(spare / (math.pi * params[P_TENSILE]
                                               * params[P_HELIX_RADIUS]))
                # Kelvin-Voigt clot under the tip, loaded once per turn: the spring's share
                # of the indentation is k / |k + i b Ω| ("penetration decreases as spring
                # behaviour becomes negligible", paper III)
                k_bc = params[P_CLOT_K]
                loss = b_bc * spin
                elastic = k_bc / math.sqrt(k_bc * k_bc + loss * loss)
                cut = min(tip_delta * elastic, min(cap, params[P_CUT_CAP]))
            # eq. 13, normal part: clot spring along -x at the tip
            fnx = -params[P_CLOT_K] * tip_delta
            fcx += fnx
            tcy += trz * fnx
            tcz += -try_ * fnx
            # eqs. 13-15: tangential force opposing the tip's motion; its moment is T_f,x
            if cut > 0.0 and rho_tip > 0.0 and omega_x_prev != 0.0:
                magnitude = math.pi * params[P_TENSILE] * cut * cut
                sign = 1.0 if omega_x_prev > 0.0 else -1.0
                sb_y = -tbz / rho_tip * (-sign * magnitude)
                sb_z = tby / rho_tip * (-sign * magnitude)
                ftx = rot[0, 1] * sb_y + rot[0, 2] * sb_z
                fty = rot[1, 1] * sb_y + rot[1, 2] * sb_z
                ftz = rot[2, 1] * sb_y + rot[2, 2] * sb_z
                fcx += ftx
                fcy += fty
                fcz += ftz
                tcx += try_ * ftz - trz * fty
                tcy += trz * ftx - trx * ftz
                tcz += trx * fty - try_ * ftx
            # eq. 13: the damper acts on the penetration only while it increases
            if tip_delta > ref_tip and b_bc > 0.0:
                _add_point_resistance(k_body, b_bc, rot, 1.0, 0.0, 0.0, trx, try_, trz)
    fex += fcx
    fey += fcy
    fez += fcz
    tex += tcx
    tey += tcy
    tez += tcz
    # ---- solve eq. (4) in the body frame --------------------------------------------------
    for i in range(3):
        rhs[i] += rot[0, i] * fex + rot[1, i] * fey + rot[2, i] * fez
        rhs[3 + i] += rot[0, i] * tex + rot[1, i] * tey + rot[2, i] * tez
    cholesky_solve6(k_body, rhs, low, sol)
    for i in range(3):
        out_v[i] = rot[i, 0] * sol[0] + rot[i, 1] * sol[1] + rot[i, 2] * sol[2]
        out_v[3 + i] = rot[i, 0] * sol[3] + rot[i, 1] * sol[4] + rot[i, 2] * sol[5]
    info[0] = tip_delta
    info[1] = cut
    info[2] = sol[3]
    info[3] = quadrant
    if record:
        aux[A_FORCE_MAG] = fmx
        aux[A_FORCE_MAG + 1] = fmy
        aux[A_FORCE_MAG + 2] = fmz
        aux[A_TORQUE_MAG] = tmx
        aux[A_TORQUE_MAG + 1] = tmy
        aux[A_TORQUE_MAG + 2] = tmz
        aux[A_FORCE_CONTACT] = fcx
        aux[A_FORCE_CONTACT + 1] = fcy
        aux[A_FORCE_CONTACT + 2] = fcz
        aux[A_TORQUE_CONTACT] = tcx
        aux[A_TORQUE_CONTACT + 1] = tcy
        aux[A_TORQUE_CONTACT + 2] = tcz
        aux[A_FIELD] = bx
        aux[A_FIELD + 1] = by
        aux[A_FIELD + 2] = bz


@njit(cache=True)
def update_front(front: np.ndarray, back_x: float, areas: np.ndarray, radii: np.ndarray,
                 params: np.ndarray, aux: np.ndarray, lysis_speed_m_per_s: float,
                 elapsed_s: float, diameter_m: float) -> None:
    """Apply the accumulated removal (eqs. 17-18) and lysis to the clot front.

    Cell (i, j) in quadrant q advances by ``4 κ w_q ψ(r_i) I_q / D²`` (eq. 17, I_q the
    integral of r_h δ² |Ω_x| dt while the tip was in quadrant q; the weights w_q sum to 4) and
    by the lysis recession ``u_lys Δt`` if it still holds clot; the front never passes the
    rear face.
    """
    n_rings, n_sectors = front.shape
    sigma = params[P_SIGMA]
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
    if elapsed_s > 0.0:
        rate = -removed_total / elapsed_s
        alpha = 1.0 - math.exp(-elapsed_s / params[P_RATE_TAU])
        aux[A_RATE_EMA] += (rate - aux[A_RATE_EMA]) * alpha


@njit(cache=True)
def run_steps(n_steps: int, dt: float, phi_in: float, omega_in: float, t_in: float,
              flow_mean_m_per_s: float, lysis_speed_m_per_s: float, pose: np.ndarray,
              aux: np.ndarray, params: np.ndarray, k_tail: np.ndarray, coef: np.ndarray,
              front: np.ndarray, edges: np.ndarray, areas: np.ndarray, radii: np.ndarray,
              diameter_m: float, trace: np.ndarray, trace_every: int) -> None:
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
    trace : (n_trace, 8) optional record [t, x, y, z, vx, vy, vz, tip penetration] every
        ``trace_every`` steps (pass an empty (0, 8) array for none).
    """
    p = pose[0:3].copy()
    q = pose[3:7].copy()
    p2 = np.empty(3)
    q2 = np.empty(4)
    wall_prev = aux[A_PREV_WALL_DELTA:A_PREV_WALL_DELTA + N_WALL_POINTS].copy()
    wall1 = np.empty(N_WALL_POINTS)
    wall2 = np.empty(N_WALL_POINTS)
    info1 = np.zeros(4)
    info2 = np.zeros(4)
    rot = np.empty((3, 3))
    k_body = np.empty((6, 6))
    low = np.zeros((6, 6))
    rhs = np.empty(6)
    sol = np.empty(6)
    values = np.empty(FIELD_VALUES)
    v1 = np.empty(6)
    v2 = np.empty(6)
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
        rates(p, q, phi, flow_mean_m_per_s, params, k_tail, coef, aux, front, edges,
              wall_prev, aux[A_PREV_TIP_DELTA], wall1, info1, False, rot, k_body, low, rhs,
              sol, values, v1, dt, abs(omega_in))
        for i in range(3):
            p2[i] = p[i] + dt * v1[i]
        quat_rotate_lab(q, v1[3], v1[4], v1[5], dt, q2)
        rates(p2, q2, phi + omega_in * dt, flow_mean_m_per_s, params, k_tail, coef, aux,
              front, edges, wall1, info1[0], wall2, info2, True, rot, k_body, low, rhs, sol,
              values, v2, dt, abs(omega_in))
        for i in range(3):
            p[i] += 0.5 * dt * (v1[i] + v2[i])
        quat_rotate_lab(q, 0.5 * (v1[3] + v2[3]), 0.5 * (v1[4] + v2[4]),
                        0.5 * (v1[5] + v2[5]), dt, q2)
        for i in range(4):
            q[i] = q2[i]
        # eq. 17 integrand r_h δ² |Ω_x|, trapezoidal in time, booked to the tip's quadrant
        integrand = 0.5 * (info1[1] ** 2 * abs(info1[2]) + info2[1] ** 2 * abs(info2[2]))
        aux[A_REMOVAL_INTEGRAL + int(info1[3])] += params[P_HELIX_RADIUS] * integrand * dt
        for i in range(N_WALL_POINTS):
            aux[A_PREV_WALL_DELTA + i] = wall1[i]
            wall_prev[i] = wall1[i]
        aux[A_PREV_TIP_DELTA] = info1[0]
        omega_x = 0.5 * (info1[2] + info2[2])
        aux[A_PREV_OMEGA_X] = omega_x
        aux[A_OMEGA_EMA] += (abs(omega_x) - aux[A_OMEGA_EMA]) * min(
            1.0, dt / params[P_STEPOUT_TAU])
        aux[A_CUT_DEPTH] = info1[1]
        if info1[0] > 0.0:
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
                trace[row, 7] = info1[0]
    pose[0:3] = p
    pose[3:7] = q
