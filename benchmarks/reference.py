"""Benchmark-only peers of jaxwheel: a numba-compiled adaptive Tsit5 and scipy's solve_ivp.

Both integrate the same reduced ODE as jaxwheel (rigid contact on y = 0, states
x, z, vx, vz, quaternion, world angular velocity; f_n in closed form; default
Cardan sequence [2, 3, 1] for w_roll), written here as plain scalar code. They
exist only to measure jaxwheel against; the package never imports them.
Needs the `bench` extra: pip install -e ".[bench]".
"""

import math

import numpy as np
from diffrax._solver.tsit5 import _tsit5_tableau as _TAB  # the Tsit5 coefficients (data)
from numba import njit, prange

A = [np.asarray(a, dtype=np.float64) for a in _TAB.a_lower]
C = np.asarray(_TAB.c, dtype=np.float64)
B_SOL = np.asarray(_TAB.b_sol, dtype=np.float64)
B_ERR = np.asarray(_TAB.b_error, dtype=np.float64)
A_MAT = np.zeros((7, 7))
for _i, _row in enumerate(A):
    A_MAT[_i + 1, : _row.size] = _row

N_STATE = 11
PARAMS = (
    "radius",
    "vAdhesion_min",
    "vSlide_min",
    "sAdhesion",
    "sSlide",
    "mu_A",
    "mu_S",
    "v_small",
    "m",
    "I_axis",
    "I_long",
    "g",
)


def params_of(wheel) -> np.ndarray:
    j, b = wheel.joint, wheel.body
    return np.array(
        [
            float(j.radius),
            float(j.vAdhesion_min),
            float(j.vSlide_min),
            float(j.sAdhesion),
            float(j.sSlide),
            float(j.mu_A),
            float(j.mu_S),
            float(j.v_small),
            float(b.m),
            float(b.I_axis),
            float(b.I_long),
            float(wheel.g),
        ]
    )


def state_of(state) -> np.ndarray:
    r, v, q, w = (np.asarray(a, dtype=np.float64) for a in (state.r_0, state.v_0, state.q, state.w_0))
    return np.concatenate([r[::2], v[::2], q, w])


@njit(cache=True, fastmath=False)
def rhs(y, p, out):
    radius, vA_min, vS_min, sA, sS, mu_A, mu_S, v_small, m, Ia, Il, g = (
        p[0],
        p[1],
        p[2],
        p[3],
        p[4],
        p[5],
        p[6],
        p[7],
        p[8],
        p[9],
        p[10],
        p[11],
    )
    vx, vz = y[2], y[3]
    qn = math.sqrt(y[4] * y[4] + y[5] * y[5] + y[6] * y[6] + y[7] * y[7])
    qw, qx, qy, qz = y[4] / qn, y[5] / qn, y[6] / qn, y[7] / qn
    wx, wy, wz = y[8], y[9], y[10]
    # frame_a x axis (for w_roll, sequence [2, 3, 1]) and z axis (wheel axis)
    bx = (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qw * qz), 2 * (qx * qz - qw * qy))
    ax, ay, az = 2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy)
    cc = math.sqrt(max(ax * ax + az * az, 1e-12))
    elx, elz = az / cc, -ax / cc  # e_long (y component 0)
    # e_lat = -(e_long x e_n) = (elz, 0, -elx) * (-1) ... computed explicitly:
    etx, ety, etz = elz, 0.0, -elx
    etx, etz = -etx, -etz
    # d = e_long x e_axis
    dx, dy, dz = 0.0 * az - elz * ay, elz * ax - elx * az, elx * ay - 0.0 * ax
    adx, ady, adz = wy * az - wz * ay, wz * ax - wx * az, wx * ay - wy * ax
    ccd = -ay * ady / cc
    vy = radius * ccd
    delx, dely, delz = radius * dx, radius * dy, radius * dz
    vcx = vx + wy * delz - wz * dely
    vcy = vy + wz * delx - wx * delz
    vcz = vz + wx * dely - wy * delx
    vl = vcx * elx + vcz * elz
    vt = vcx * etx + vcy * ety + vcz * etz
    sq = vl * vl + vt * vt
    vs = (math.sqrt(sq) if sq > 0 else 0.0) + v_small
    # |w_roll| = |w . unit(e_y x b_x)|
    nx, ny, nz = bx[2], 0.0, -bx[0]
    n2 = nx * nx + nz * nz
    if n2 < 1e-24:
        wr = abs(wx * ax + wy * ay + wz * az)
    else:
        wr = abs((wx * nx + wz * nz) / math.sqrt(n2))
    vA = max(vA_min, sA * abs(radius * wr))
    vS = max(vS_min, sS * abs(radius * wr))
    # limit_S_triple(vA, vS, mu_A, mu_S, vs), vs > 0
    if vs <= vA:
        xi = vs / vA
        mu = mu_A * (1.5 * xi - 0.5 * xi**3)
    elif vS > vA:
        u = (2 * vs - vS - vA) / (vS - vA)
        u = min(max(u, -1.0), 1.0)
        mu = 0.5 * (mu_A + mu_S) + 0.5 * (mu_S - mu_A) * (1.5 * u - 0.5 * u**3)
    elif vS == vA:
        mu = mu_S
    else:
        mu = mu_A
    fac = mu / vs
    ux = -fac * (vt * etx + vl * elx)
    uy = 1.0 - fac * vt * ety
    uz = -fac * (vt * etz + vl * elz)
    # p = I^-1 (delta x u); w_dot0 = -I^-1 (w x I w)
    tx, ty, tz = dely * uz - delz * uy, delz * ux - delx * uz, delx * uy - dely * ux
    k1 = (1.0 / Ia - 1.0 / Il) * (ax * tx + ay * ty + az * tz)
    px, py, pz = tx / Il + k1 * ax, ty / Il + k1 * ay, tz / Il + k1 * az
    wa = wx * ax + wy * ay + wz * az
    gx, gy, gz = (Ia - Il) * wa * adx, (Ia - Il) * wa * ady, (Ia - Il) * wa * adz
    k2 = (1.0 / Ia - 1.0 / Il) * (ax * gx + ay * gy + az * gz)
    w0x, w0y, w0z = -(gx / Il + k2 * ax), -(gy / Il + k2 * ay), -(gz / Il + k2 * az)
    kx, kz = -az, ax  # e_axis x e_y
    ratio = radius * ay / cc
    alpha = uy / m + ratio * (px * kx + pz * kz)
    wxad_y = wz * adx - wx * adz
    beta = g - radius * ady * ady / cc**3 - ratio * (w0x * kx + w0z * kz + wxad_y)
    fn = beta / alpha
    out[0] = vx
    out[1] = vz
    out[2] = fn * ux / m
    out[3] = fn * uz / m
    out[4] = 0.5 * (-wx * qx - wy * qy - wz * qz) * qn
    out[5] = 0.5 * (wx * qw + wy * qz - wz * qy) * qn
    out[6] = 0.5 * (wy * qw + wz * qx - wx * qz) * qn
    out[7] = 0.5 * (wz * qw + wx * qy - wy * qx) * qn
    out[8] = fn * px + w0x
    out[9] = fn * py + w0y
    out[10] = fn * pz + w0z
    return fn


@njit(cache=True)
def _err_norm(y0, y1, err, rtol, atol):
    s = 0.0
    for i in range(y0.size):
        sc = atol + rtol * max(abs(y0[i]), abs(y1[i]))
        s += (err[i] / sc) ** 2
    return math.sqrt(s / y0.size)


@njit(cache=True)
def solve(y0, p, ts, rtol, atol, A_MAT, C, B_SOL, B_ERR, out):
    """Adaptive Tsit5 with an I-controller; saves at ts by cubic Hermite interpolation.

    Returns (accepted steps, right-hand-side evaluations)."""
    n = y0.size
    k = np.empty((7, n))
    y = y0.copy()
    ytmp = np.empty(n)
    ynew = np.empty(n)
    err = np.empty(n)
    t, t1 = ts[0], ts[-1]
    nfev = 0
    rhs(y, p, k[0])
    nfev += 1
    # initial step (Hairer-Norsett-Wanner)
    d0 = _err_norm(y, y, y, rtol, atol)
    d1 = _err_norm(y, y, k[0], rtol, atol)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    for i in range(n):
        ytmp[i] = y[i] + h0 * k[0, i]
    rhs(ytmp, p, k[1])
    nfev += 1
    for i in range(n):
        err[i] = k[1, i] - k[0, i]
    d2 = _err_norm(y, y, err, rtol, atol) / h0
    h1 = max(1e-6, h0 * 1e-3) if max(d1, d2) <= 1e-15 else (0.01 / max(d1, d2)) ** (1.0 / 5.0)
    h = min(100 * h0, h1)
    out[0, :] = y
    j = 1
    accepted = 0
    while t < t1 and accepted < 1_000_000:
        h = min(h, t1 - t)
        for s in range(1, 7):
            for i in range(n):
                acc = 0.0
                for r in range(s):
                    acc += A_MAT[s, r] * k[r, i]
                ytmp[i] = y[i] + h * acc
            rhs(ytmp, p, k[s])
            nfev += 1
        for i in range(n):
            acc = 0.0
            e = 0.0
            for r in range(7):
                acc += B_SOL[r] * k[r, i]
                e += B_ERR[r] * k[r, i]
            ynew[i] = y[i] + h * acc
            err[i] = h * e
        en = _err_norm(y, ynew, err, rtol, atol)
        if en <= 1.0:
            tn = t + h
            # k[6] is f(ynew) (FSAL): Hermite interpolation on [t, tn]
            while j < ts.size and ts[j] <= tn + 1e-14:
                th = (ts[j] - t) / h
                h00 = 2 * th**3 - 3 * th**2 + 1
                h10 = th**3 - 2 * th**2 + th
                h01 = -2 * th**3 + 3 * th**2
                h11 = th**3 - th**2
                for i in range(n):
                    out[j, i] = h00 * y[i] + h10 * h * k[0, i] + h01 * ynew[i] + h11 * h * k[6, i]
                j += 1
            t = tn
            y[:] = ynew
            k[0, :] = k[6, :]
            accepted += 1
        factor = 10.0 if en == 0.0 else min(10.0, max(0.2, 0.9 * en ** (-1.0 / 5.0)))
        h = h * factor
    return accepted, nfev


@njit(parallel=True, cache=True)
def solve_batch(y0s, ps, ts, rtol, atol, A_MAT, C, B_SOL, B_ERR, finals):
    nb = y0s.shape[0]
    steps = np.zeros(nb, dtype=np.int64)
    for b in prange(nb):
        out = np.empty((ts.size, y0s.shape[1]))
        steps[b], _ = solve(y0s[b], ps[b], ts, rtol, atol, A_MAT, C, B_SOL, B_ERR, out)
        finals[b, :] = out[-1]
    return steps


def numba_solve(y0, p, ts, rtol, atol):
    out = np.empty((ts.size, y0.size))
    acc, nfev = solve(y0, p, ts, rtol, atol, A_MAT, C, B_SOL, B_ERR, out)
    return out, acc, nfev


def numba_solve_batch(y0s, ps, ts, rtol, atol):
    finals = np.empty_like(y0s)
    steps = solve_batch(y0s, ps, ts, rtol, atol, A_MAT, C, B_SOL, B_ERR, finals)
    return finals, steps


def scipy_solve(y0, p, ts, rtol, atol):
    """scipy.integrate.solve_ivp (RK45) with the same right-hand side as plain Python scalars."""
    from scipy.integrate import solve_ivp

    py_rhs = rhs.py_func
    p_list = [float(v) for v in p]
    buf = [0.0] * y0.size

    def f(t, y):
        # plain Python floats: NumPy scalars would make every operation several times slower
        py_rhs(y.tolist(), p_list, buf)
        return np.array(buf)

    sol = solve_ivp(f, (ts[0], ts[-1]), y0, method="RK45", t_eval=ts, rtol=rtol, atol=atol)
    return sol.y.T, sol.nfev


def numba_threads() -> int:
    import numba

    return numba.get_num_threads()
