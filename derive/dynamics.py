"""Newton–Euler inverse dynamics of one cut-open leg (thesis eq. 3-17) and its joint motion.

The leg is cut at the platform (Hooke) joint: the platform's wrench on the leg is an input. The
closed-chain assembly (platform balance, zero passive torques) is done in the runtime from these
pieces, in CasADi, so that everything stays differentiable.

Frames and bodies: body j moves with joint j and is described in D-H frame j; bodies 1-3 are the
links L1, L2, L3; bodies 4 (Hooke cross) and 5 are massless; frame 5's origin is the Hooke centre.
"""
import sympy as sp

from .codegen import FunctionSpec
from .dh import (ACTUATED, L1, L2, L3, LEG_GEOMETRY, LINKS, PLATFORM, a_matrices, close_chain, frames_in_leg,
                 orientation_closure, p, phi, q, rot_z)
from .identities import matrix_vanishes, vanishes
from .kinematics import chain_position, hooke_local, ik_terms, leg_coordinates, plain_sqrt, raw_angles, wrap

qd = sp.Matrix([sp.Symbol(f"d{s.name}", real=True) for s in q])
qdd = sp.Matrix([sp.Symbol(f"dd{s.name}", real=True) for s in q])
pd = sp.Matrix(sp.symbols("pd1:4", real=True))
pdd = sp.Matrix(sp.symbols("pdd1:4", real=True))
gravity = sp.Matrix(sp.symbols("g1:4", real=True))
wrench = sp.Matrix(sp.symbols("wf1:4", real=True) + sp.symbols("wn1:4", real=True))
elbow, wrist = sp.symbols("elbow wrist", real=True)

LINK_COUNT = len(LINKS)
_inertia_names = ("xx", "yy", "zz", "xy", "xz", "yz")
# Barycentric parameters of link j, in frame j: torques are linear in them (the regressor's columns).
masses = sp.symbols(f"m1:{LINK_COUNT + 1}", real=True)
first_moments = [sp.Matrix(sp.symbols(f"hx{j} hy{j} hz{j}", real=True)) for j in range(1, LINK_COUNT + 1)]  # h = m c
inertias = [sp.symbols(" ".join(f"I{n}{j}" for n in _inertia_names), real=True)
            for j in range(1, LINK_COUNT + 1)]  # about O_j


def inertia_matrix(I):
    xx, yy, zz, xy, xz, yz = I
    return sp.Matrix([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def inertial_vector():
    """Per-leg inertial parameters, 10 per link j = 1..3 (frame j): mass m_j, first moment
    h_j = m_j c_j (hx, hy, hz) and the inertia about frame j's origin (Ixx Iyy Izz Ixy Ixz Iyz)."""
    return sp.Matrix([x for j in range(LINK_COUNT) for x in (masses[j], *first_moments[j], *inertias[j])])


def link_wrench(m, h, I, omega, omegad, vd):
    """Inertial force F and moment N about the frame origin O of a body with mass m, first moment
    h and inertia I about O, moving with ω, ω̇ and origin acceleration v̇ (all in its frame)."""
    F = m * vd + omegad.cross(h) + omega.cross(omega.cross(h))
    N = I * omegad + omega.cross(I * omega) + h.cross(vd)
    return F, N


def prove_barycentric():
    """link_wrench with h = m c and I_O = I_C + m (c·c E − c cᵀ) is the COM form of thesis eq. 3-17:
    F = m v̇_c and N_O = I_C ω̇ + ω × I_C ω + c × F. The backward pass adds N_O where the COM form
    adds N_C + c × F, so τ, f and n of the two recursions are equal."""
    omega, omegad, vd, c = (sp.Matrix(sp.symbols(f"{n}1:4", real=True)) for n in ("w", "wd", "a", "c"))
    m = sp.Symbol("m", real=True)
    I_c = inertia_matrix(sp.symbols("Jxx Jyy Jzz Jxy Jxz Jyz", real=True))
    I_o = I_c + m * (c.dot(c) * sp.eye(3) - c * c.T)
    F, N = link_wrench(m, m * c, I_o, omega, omegad, vd)
    F_com = m * (omegad.cross(c) + omega.cross(omega.cross(c)) + vd)
    N_com = I_c * omegad + omega.cross(I_c * omega) + c.cross(F_com)
    if not (matrix_vanishes(F - F_com) and matrix_vanishes(N - N_com)):
        raise AssertionError("the barycentric link wrench is not the centre-of-mass one")


def jacobian_inverse(theta):
    """(∂h/∂θ)⁻¹ for h = hooke_local(θ), as a block inverse (joint_motion proves it).

    Rows x, z depend on (θ1, θ2) like a planar 2R arm (determinant L1 b sin θ2, b = L2 + L3 cos θ3),
    row y on θ3 alone (L3 cos θ3): det J = −L1 b L3 sin θ2 cos θ3.
    """
    h = hooke_local(theta)
    b = L2 + L3 * sp.cos(theta[2])
    planar = L1 * b * sp.sin(theta[1])
    c12, s12, t3 = sp.cos(theta[0] + theta[1]), sp.sin(theta[0] + theta[1]), sp.tan(theta[2])
    return sp.Matrix([
        [b * c12 / planar, b * t3 / planar, b * s12 / planar],
        [-h[0] / planar, -(L1 * sp.cos(theta[1]) + b) * t3 / planar, -h[2] / planar],
        [0, 1 / (L3 * sp.cos(theta[2])), 0],
    ])


def joint_motion():
    """q, q̇, q̈ of one leg from (p, ṗ, p̈): closed-form IK and the inverse of the chain Jacobian.

    The Hooke centre h(θ1, θ2, θ3) moves with the platform, so J θ̇ = Rz(−φ) ṗ and
    J θ̈ = Rz(−φ) p̈ − J̇ θ̇ with J = ∂h/∂θ; dh.orientation_closure gives the rest.
    """
    theta = sp.Matrix(raw_angles(ik_terms(*leg_coordinates(p), plain_sqrt)))  # the proved closed form

    t = sp.Matrix(sp.symbols("t1:4", real=True))  # stand-ins for θ1..θ3 while differentiating
    td = sp.Matrix(sp.symbols("td1:4", real=True))
    h = hooke_local(t)
    J = h.jacobian(t)
    Jdot_td = (J * td).jacobian(t) * td  # J̇ θ̇
    rot = rot_z(-phi)[:3, :3]
    Jinv = jacobian_inverse(t)
    if not matrix_vanishes(J * Jinv - sp.eye(3)):
        raise AssertionError("jacobian_inverse is not the inverse of dh/dtheta")
    vel = Jinv * (rot * pd)
    acc = Jinv * (rot * pdd - Jdot_td.xreplace(dict(zip(td, vel))))
    sub = dict(zip(t, theta))
    vel, acc = vel.xreplace(sub), acc.xreplace(sub)  # symbols for expressions: xreplace, not the slower subs
    return (sp.Matrix([wrap(a) for a in close_chain(theta)]), sp.Matrix(close_chain(vel, rates=True)),
            sp.Matrix(close_chain(acc, rates=True)))


def newton_euler(a_mats):
    """Thesis eq. 3-17 for joints 1..5 with bodies 1..3 massive; the platform wrench at frame 5.

    Forward: ω, ω̇, v̇ and gravity g of every frame, then each link's inertial force F and moment N
    about its frame origin from its barycentric parameters (link_wrench; equal to the thesis's COM
    form, prove_barycentric). Backward: f_i, n_i, the force and moment body i−1 exerts on body i at
    joint i (frame i, n about its origin), with each link's weight (m g at its COM: m g, h × g about
    the origin), and τ_i = n_i · z_i.
    """
    z = sp.Matrix([0, 0, 1])
    joints = len(q)
    rots = [A[:3, :3] for A in a_mats[:joints]]  # R_{i-1,i}
    offsets = [A[:3, 3] for A in a_mats[:joints]]  # origin of frame i in frame i-1
    base = rot_z(phi)[:3, :3]
    omega, omegad = sp.zeros(3, 1), sp.zeros(3, 1)
    vd, g = sp.zeros(3, 1), base.T * gravity
    Fs, Ns, weights, omegas = [], [], [], []
    for i in range(joints):
        Rt = rots[i].T  # R_{i,i-1}
        vd = Rt * (omegad.cross(offsets[i]) + omega.cross(omega.cross(offsets[i])) + vd)
        g = Rt * g
        omegad = Rt * omegad + (Rt * omega).cross(qd[i] * z) + qdd[i] * z
        omega = Rt * omega + qd[i] * z
        omegas.append(omega)
        if i < LINK_COUNT:
            F, N = link_wrench(masses[i], first_moments[i], inertia_matrix(inertias[i]), omega, omegad, vd)
            Fs.append(F)
            Ns.append(N)
            weights.append((masses[i] * g, first_moments[i].cross(g)))
    # Frames 0..5 in the base: rotations to express the tip wrench and report base-frame values.
    frame_rot = [base * T[:3, :3] for T in frames_in_leg(a_mats)[:joints]]
    f_next = -(frame_rot[-1].T * wrench[:3, 0])  # what body 5 exerts on the platform
    n_next = -(frame_rot[-1].T * wrench[3:, 0])
    R_next, P_next = sp.eye(3), sp.zeros(3, 1)  # the tip wrench acts at frame 5's origin
    f_out, n_out = [None] * joints, [None] * joints
    for i in reversed(range(joints)):
        F = Fs[i] - weights[i][0] if i < LINK_COUNT else sp.zeros(3, 1)  # link_wrench is linear in v̇ − g
        N = Ns[i] - weights[i][1] if i < LINK_COUNT else sp.zeros(3, 1)
        f = R_next * f_next + F
        n = N + R_next * n_next + P_next.cross(R_next * f_next)
        f_out[i], n_out[i] = f, n
        f_next, n_next = f, n
        R_next, P_next = rots[i], offsets[i]
    tau = sp.Matrix([n[2] for n in n_out])
    f_base = sp.Matrix.hstack(*(Rb * f for Rb, f in zip(frame_rot, f_out)))
    n_base = sp.Matrix.hstack(*(Rb * n for Rb, n in zip(frame_rot, n_out)))
    first, second = PLATFORM
    hooke_axis = frame_rot[first][:, 2].cross(frame_rot[second][:, 2])  # z4 × z5: the moment the cross carries
    # The runtime's closed-chain solve relies on this moment doing no work at the passive joints 2 and 3.
    closure = orientation_closure()
    for j in (j for j in range(joints) if j != ACTUATED and j not in PLATFORM):
        if not vanishes(hooke_axis.dot(frame_rot[j][:, 2]).subs(closure)):
            raise AssertionError(f"z4 × z5 is not perpendicular to z{j + 1}")
    return {
        "tau": tau,
        "f": sp.Matrix.hstack(*f_out), "n": sp.Matrix.hstack(*n_out),
        "f_base": f_base, "n_base": n_base,
        "F": sp.Matrix.hstack(*Fs), "N": sp.Matrix.hstack(*Ns),
        "F_base": sp.Matrix.hstack(*(frame_rot[i] * F for i, F in enumerate(Fs))),
        "N_base": sp.Matrix.hstack(*(frame_rot[i] * N for i, N in enumerate(Ns))),
        "h_base": sp.Matrix.hstack(*(frame_rot[i] * first_moments[i] for i in range(LINK_COUNT))),
        "hooke_axis": hooke_axis,
    }


def derive():
    a_mats = a_matrices()
    chain_position(frames_in_leg(a_mats)[-1])  # proves hooke_local, which joint_motion differentiates
    leg = sp.Matrix(LEG_GEOMETRY)
    q_out, qd_out, qdd_out = joint_motion()
    prove_barycentric()
    ne = newton_euler(a_mats)
    ne_inputs = (("q", q), ("qd", qd), ("qdd", qdd), ("leg", leg), ("inertial", inertial_vector()),
                 ("gravity", gravity), ("wrench", wrench))
    return [
        FunctionSpec(
            "leg_joint_motion",
            "Joint angles, velocities, accelerations (5 each) of one leg from the platform's p, pd, pdd.",
            (("p", p), ("pd", pd), ("pdd", pdd), ("leg", leg), ("branch", sp.Matrix([elbow, wrist]))),
            (("q", q_out), ("qd", qd_out), ("qdd", qdd_out)),
        ),
        FunctionSpec(
            "leg_newton_euler",
            "Newton-Euler recursion of one leg with the platform's wrench (f, n; base frame, at the Hooke "
            "centre) on it: joint torques tau (5), joint forces/moments f, n (3x5, frame i and base; n about "
            "frame i's origin), link inertial forces/moments F, N (3x3; N about frame j's origin), the links' first "
            "moments m c in the base frame h_base (3x3), and the Hooke cross's moment axis z4 x z5 (base). The "
            "inertial input is barycentric: tau, f, n are linear in it.",
            ne_inputs,
            tuple((name, ne[name]) for name in
                  ("tau", "f", "n", "f_base", "n_base", "F", "N", "F_base", "N_base", "h_base", "hooke_axis")),
        ),
    ]
