"""Reference inverse dynamics of the 3-RRRT robot by the principle of virtual work.

Independent of any Newton-Euler code: the platform position p is the generalized coordinate,
every body's centre of mass x_b(p) and rotation R_b(p) come from the closed-form IK and the
modified D-H chain (conventions in /tmp/conventions.md), and all velocities, accelerations and
Jacobians are exact CasADi AD derivatives of those expressions.

    Q   = sum_b J_b^T (m_b a_b - m_b g) + J_wb^T (I_b w_b' + w_b x I_b w_b) - J_p^T F_ext
    tau = J_a^{-T} Q,   J_a = d(t1_1, t1_2, t1_3)/dp

SI units throughout.
"""

import json

import casadi as ca
import numpy as np

PHI = np.deg2rad([0.0, 120.0, 240.0])

# (cos alpha_{j-1}, sin alpha_{j-1}) for frames 1..6 exactly, so that no 6e-17 residue of
# cos(pi/2) leaks into the chain.
ALPHA_CS = [(0, 1), (1, 0), (0, -1), (1, 0), (0, 1), (0, 1)]


def _resolve(params):
    """Fill in the documented defaults; returns plain lists so the result is a cache key."""
    L3 = np.broadcast_to(np.asarray(params["L3"], float), (3,))
    m = [float(v) for v in params["m"]]
    lengths = [[float(params["L1"]), float(params["L2"]), float(L3[k])] for k in range(3)]
    if "com" in params:
        com = [[list(map(float, c)) for c in params["com"]]] * 3
    else:
        com = [[[lengths[k][j] / 2, 0.0, 0.0] for j in range(3)] for k in range(3)]
    if "inertia" in params:
        inertia = [[np.asarray(I, float).tolist() for I in params["inertia"]]] * 3
    else:
        inertia = [[np.diag([0.0, 1.0, 1.0]) * m[j] * lengths[k][j] ** 2 / 12
                    for j in range(3)] for k in range(3)]
        inertia = [[I.tolist() for I in leg] for leg in inertia]
    return {
        "L1": float(params["L1"]), "L2": float(params["L2"]), "L3": L3.tolist(),
        "R": float(params["R"]), "r": float(params["r"]), "m": m, "mp": float(params["mp"]),
        "com": com, "inertia": inertia,
        "gravity": list(map(float, params.get("gravity", [0.0, 0.0, -9.81]))),
        "F_ext": list(map(float, params.get("F_ext", [0.0, 0.0, 0.0]))),
    }


def _dh(ca_, sa, a, theta):
    """Craig's A_j = Rot(x, alpha) Trans(a, 0, 0) Rot(z, theta) (all d_j = 0)."""
    c, s = ca.cos(theta), ca.sin(theta)
    return ca.vertcat(
        ca.horzcat(c, -s, 0, a),
        ca.horzcat(ca_ * s, ca_ * c, -sa, 0),
        ca.horzcat(sa * s, sa * c, ca_, 0),
        ca.horzcat(0, 0, 0, 1),
    )


def _rz4(phi):
    c, s = np.cos(phi), np.sin(phi)
    return ca.DM([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])


def _leg_frames(P, k, p):
    """Closed-form IK (elbow +, cos t3 >= 0) of leg k; returns t1 and base-frame poses T1..T6."""
    L1, L2, L3, R, r = P["L1"], P["L2"], P["L3"][k], P["R"], P["r"]
    c, s = float(np.cos(PHI[k])), float(np.sin(PHI[k]))
    x = c * p[0] + s * p[1] + r - R
    y = -s * p[0] + c * p[1]
    z = p[2]
    s3 = y / L3
    c3 = ca.sqrt(1 - s3**2)
    t3 = ca.atan2(s3, c3)
    b = L2 + L3 * c3
    t2 = ca.acos((x**2 + z**2 - L1**2 - b**2) / (2 * L1 * b))
    t1 = ca.atan2(z, x) - ca.atan2(b * ca.sin(t2), L1 + b * ca.cos(t2))
    thetas = [t1, t2, t3, -t3, -np.pi - t1 - t2, 0]
    a_prev = [R, L1, L2, L3, 0, r]
    T = _rz4(PHI[k])
    frames = []
    for (cj, sj), a, th in zip(ALPHA_CS, a_prev, thetas):
        T = ca.mtimes(T, _dh(cj, sj, a, th))
        frames.append(T)
    return t1, frames


def _bodies(P, p):
    """(name, mass, x_b, R_b, body-frame inertia) of every massive body, as SX of p."""
    bodies, t1 = [], []
    for k in range(3):
        t1k, T = _leg_frames(P, k, p)
        t1.append(t1k)
        for j in range(3):
            Rb, ob = T[j][:3, :3], T[j][:3, 3]
            xb = ob + ca.mtimes(Rb, ca.DM(P["com"][k][j]))
            bodies.append((f"leg{k + 1}_link{j + 1}", P["m"][j], xb, Rb, ca.DM(P["inertia"][k][j])))
    # The platform centre through leg 1's chain (equal to p when the IK closes the chain; the
    # self-check verifies that). It does not rotate, so its inertia is irrelevant.
    T6 = _leg_frames(P, 0, p)[1][5]
    bodies.append(("platform", P["mp"], T6[:3, 3], T6[:3, :3], ca.DM.zeros(3, 3)))
    return bodies, ca.vertcat(*t1)


def _build(P):
    p, pd, pdd = ca.SX.sym("p", 3), ca.SX.sym("pd", 3), ca.SX.sym("pdd", 3)
    g, F = ca.DM(P["gravity"]), ca.DM(P["F_ext"])
    bodies, t1 = _bodies(P, p)

    Q = ca.SX.zeros(3)
    KE = PE = dKE = dPE = 0
    xs, vs, ws = [], [], []
    for name, m, x, Rb, Ib in bodies:
        J = ca.jacobian(x, p)
        v = ca.mtimes(J, pd)
        a = ca.mtimes(J, pdd) + ca.mtimes(ca.jacobian(v, p), pd)
        # [w]x = Rdot R^T; the skew part is taken so rounding never leaves a symmetric residue.
        Rdot = ca.reshape(ca.mtimes(ca.jacobian(ca.vec(Rb), p), pd), 3, 3)
        W = ca.mtimes(Rdot, Rb.T)
        w = 0.5 * ca.vertcat(W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1])
        Jw = ca.jacobian(w, pd)  # w is linear in pd
        wd = ca.mtimes(Jw, pdd) + ca.mtimes(ca.jacobian(w, p), pd)
        I = ca.mtimes([Rb, Ib, Rb.T])  # base-frame inertia about the centre of mass
        Iw = ca.mtimes(I, w)
        Q += ca.mtimes(J.T, m * (a - g)) + ca.mtimes(Jw.T, ca.mtimes(I, wd) + ca.cross(w, Iw))
        KE += 0.5 * m * ca.dot(v, v) + 0.5 * ca.dot(w, Iw)
        PE += -m * ca.dot(g, x)
        # d/dt(w.I w / 2) = w.I w' because dI/dt = [w]x I - I [w]x contributes w.(..)w = 0.
        dKE += m * ca.dot(v, a) + ca.dot(w, ca.mtimes(I, wd))
        dPE += -m * ca.dot(g, v)
        xs.append(x)
        vs.append(v)
        ws.append(w)
    Jp = ca.jacobian(bodies[-1][2], p)
    Q -= ca.mtimes(Jp.T, F)

    Ja = ca.jacobian(t1, p)
    tau = ca.solve(Ja.T, Q)
    t1dot = ca.mtimes(Ja, pd)
    P_ext = ca.dot(F, ca.mtimes(Jp, pd))

    dyn = ca.Function("vw_dyn", [p, pd, pdd], [tau, t1dot, KE, PE, dKE, dPE, P_ext],
                      ["p", "pd", "pdd"], ["tau", "t1dot", "KE", "PE", "dKE", "dPE", "P_ext"])
    kin = ca.Function("vw_kin", [p, pd], [ca.horzcat(*xs), ca.horzcat(*vs), ca.horzcat(*ws)],
                      ["p", "pd"], ["x", "v", "omega"])
    return dyn, kin, [b[0] for b in bodies]


_CACHE = {}


def _functions(params):
    P = _resolve(params)
    key = json.dumps(P, sort_keys=True)
    if key not in _CACHE:
        _CACHE[key] = _build(P)
    return _CACHE[key]


def inverse_dynamics(params, p, pd, pdd):
    """Actuator torques and energy bookkeeping at platform state (p, pd, pdd).

    Returns tau (3,), t1dot (3,), KE, PE, dKE, dPE and P_ext (power of F_ext on the platform),
    so that sum(tau * t1dot) + P_ext = dKE + dPE.
    """
    dyn = _functions(params)[0]
    out = dyn(p=np.asarray(p, float), pd=np.asarray(pd, float), pdd=np.asarray(pdd, float))
    vec = {"tau", "t1dot"}
    return {k: np.asarray(v).ravel() if k in vec else float(v) for k, v in out.items()}


def body_kinematics(params, p, pd):
    """Centre-of-mass positions x, velocities v and angular velocities omega (each (10, 3),
    rows in the order of "names": leg1_link1..leg3_link3, platform)."""
    kin, names = _functions(params)[1:]
    out = kin(p=np.asarray(p, float), pd=np.asarray(pd, float))
    return {"names": names, **{k: np.asarray(v).T for k, v in out.items()}}
