"""The paper's Lagrangian, derived with sympy one step at a time (DeJong et al. 2016, Sect. 3).

Every function below is one step of the paper and names its equations. Parameters stay
symbolic (``R, M, I_s, m, I_b, r_m, r_p, g``) so that one derivation serves every preset.

Coordinates (Eq. 7): ``q = [phi, theta, psi, x, y, a1, a2, a3, a4]``, velocities ``qd``.
Frames: world W (z up), body B (shell centre, ``W_R_B = Rz(phi) Rx(theta) Rz(psi)``), motor
frame i (``B_R_i``, fixed in the shell) and pendulum frame i (``B_R_i Rz(a_i)``, fixed in
pendulum i). All vectors carry their frame in their name (``B_w`` is the shell's angular
velocity expressed in B).

Two variants of the kinetic energy (see :func:`energies`):

``corrected``
    each bob is a point mass m plus a tiny isotropic ball of inertia ``I_b`` about its own
    centre, rigidly attached to pendulum i (the same bob the model files describe);
``paper_literal``
    Eq. 20-24 as printed: the bob's translational energy (Eq. 20, with the printed M -> m
    erratum corrected) PLUS the "parallel-axis" rotational energy of Eq. 22-23.

How V is obtained (fast and exact). Eq. 18 defines ``V = Mdot qd - dK/dq``. Rather than
differentiating the 45 entries of M along every coordinate (Christoffel symbols, about 3x more
arithmetic after cse), every kinetic term is written as ``1/2 c |u|^2`` with ``u = J(q) qd`` a
vector expressed in B whose world counterpart ``W_R_B u`` is either the time derivative of a
position (bob velocities) or an angular velocity met by an isotropic inertia. For such terms
Lagrange's equations give exactly

    V = sum_terms c J^T (Jdot qd + B_w x u),      Jdot qd = sum_l (du/dq_l) qd_l,

(the ``B_w x u`` turns the B-frame derivative into the world-frame one; for angular velocities
met by an isotropic inertia the gyroscopic term ``w x I w`` vanishes). The identity is checked
against the brute-force ``Mdot qd - dK/dq`` by :func:`coriolis_brute_force` in the tests.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

#: The two kinetic-energy variants (see the module docstring and :func:`energies`).
VARIANTS = ("corrected", "paper_literal")

#: Order of the parameter tuple every generated function takes.
PARAM_NAMES = ("R", "M", "I_s", "m", "I_b", "r_m", "r_p", "g")

#: Order of the torque / damping inputs of the generalized forces (Eq. 30).
FORCE_NAMES = ("tau1", "tau2", "tau3", "tau4", "b_roll", "b_motor")


@dataclass(frozen=True)
class Symbols:
    """The symbols of the derivation: coordinates, velocities, accelerations, parameters."""

    q: tuple
    qd: tuple
    qdd: tuple
    params: dict
    forces: dict

    @property
    def alpha(self) -> tuple:
        return self.q[5:]

    @property
    def alpha_d(self) -> tuple:
        return self.qd[5:]


def coordinates() -> Symbols:
    """Generalized coordinates (Eq. 7), their rates, and the symbolic parameters."""
    q = sp.symbols("phi theta psi x y a1 a2 a3 a4", real=True)
    qd = sp.symbols("dphi dtheta dpsi dx dy da1 da2 da3 da4", real=True)
    qdd = sp.symbols("ddphi ddtheta ddpsi ddx ddy dda1 dda2 dda3 dda4", real=True)
    params = {name: sp.Symbol(name, positive=True) for name in PARAM_NAMES}
    forces = {name: sp.Symbol(name, real=True) for name in FORCE_NAMES}
    return Symbols(tuple(q), tuple(qd), tuple(qdd), params, forces)


# -- elementary rotations (exact) -------------------------------------------------------------
def _rot_x(c, s) -> sp.Matrix:
    return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(c, s) -> sp.Matrix:
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rot_z(c, s) -> sp.Matrix:
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@dataclass(frozen=True)
class Transforms:
    """Result of :func:`transforms` (Eq. 1-6)."""

    W_R_B: sp.Matrix
    B_R: tuple  # B_R_i, motor frame i -> body, i = 1..4
    i_p: tuple  # bob i in motor frame i (Eq. 3)
    B_p: tuple  # bob i in the body frame (Eq. 4-5)
    W_p: tuple  # bob i in the world frame, centre at height R (Eq. 6)
    B_axis: tuple  # motor axis i in the body frame, B_R_i e_z


def transforms(sym: Symbols) -> Transforms:
    """Homogeneous transforms of the paper, Eq. 1-6, as rotations plus positions.

    * Eq. 1-2: world -> body, ``W_R_B = Rz(phi) Rx(theta) Rz(psi)``, centre at ``(x, y, R)``
      (the centre stays at height R above the ground plane z = 0).
    * Eq. 3: bob i in motor frame i at ``(r_p cos a_i, r_p sin a_i, r_m)``.
    * Eq. 4-5: tetrahedral mounting ``B_R_1 = I``, ``B_R_2 = Ry(eps)``,
      ``B_R_3 = Rz(120 deg) Ry(eps)``, ``B_R_4 = Rz(-120 deg) Ry(eps)``, built exactly from
      ``cos eps = -1/3``, ``sin eps = 2 sqrt(2)/3``, ``cos 120 = -1/2``, ``sin 120 = sqrt(3)/2``.
    * Eq. 6: world position of bob i, ``W_p_i = (x, y, R) + W_R_B B_R_i i_p_i``.
    """
    phi, theta, psi, x, y = sym.q[:5]
    R = sym.params["R"]
    r_m, r_p = sym.params["r_m"], sym.params["r_p"]
    W_R_B = (
        _rot_z(sp.cos(phi), sp.sin(phi))
        * _rot_x(sp.cos(theta), sp.sin(theta))
        * _rot_z(sp.cos(psi), sp.sin(psi))
    )
    c_eps, s_eps = sp.Rational(-1, 3), 2 * sp.sqrt(2) / 3
    c_120, s_120 = sp.Rational(-1, 2), sp.sqrt(3) / 2
    R_eps = _rot_y(c_eps, s_eps)
    B_R = (
        sp.eye(3),
        R_eps,
        _rot_z(c_120, s_120) * R_eps,
        _rot_z(c_120, -s_120) * R_eps,
    )
    i_p = tuple(sp.Matrix([r_p * sp.cos(a), r_p * sp.sin(a), r_m]) for a in sym.alpha)
    B_p = tuple(B_R[i] * i_p[i] for i in range(4))
    centre = sp.Matrix([x, y, R])
    W_p = tuple(centre + W_R_B * B_p[i] for i in range(4))
    B_axis = tuple(B_R[i][:, 2] for i in range(4))
    return Transforms(W_R_B, B_R, i_p, B_p, W_p, B_axis)


@dataclass(frozen=True)
class Velocities:
    """Result of :func:`velocities` (Eq. 8-14). All 3-vectors, frame in the name."""

    W_w: sp.Matrix  # shell angular velocity in W (Eq. 11)
    B_w: sp.Matrix  # shell angular velocity in B (Eq. 12)
    W_v_centre: sp.Matrix  # (xd, yd, 0) (Eq. 8)
    B_v_centre: sp.Matrix  # W_R_B^T (xd, yd, 0)
    B_v_bob: tuple  # bob i velocity, expressed in B (Eq. 9-10)
    B_w_pend: tuple  # pendulum i angular velocity, expressed in B (Eq. 13-14)
    B_v_rel: tuple  # bob i velocity relative to the centre, B_w x B_p_i + dB_p_i/da_i a_i_dot


def velocities(sym: Symbols, tf: Transforms) -> Velocities:
    """Velocities, Eq. 8-14.

    * Eq. 8: centre velocity ``(xd, yd, 0)``.
    * Eq. 9-10: bob velocity ``W_R_B (B_v_centre + B_w x B_p_i + dB_p_i/da_i a_i_dot)``; we keep
      it expressed in B (same norm, much shorter expressions).
    * Eq. 11: ``W_w = [thd c_phi + psd s_phi s_th, thd s_phi - psd c_phi s_th, phd + psd c_th]``.
    * Eq. 12: ``B_w = [phd s_psi s_th + thd c_psi, phd c_psi s_th - thd s_psi, phd c_th + psd]``.
    * Eq. 13-14: pendulum i: ``B_w_i = B_w + B_R_i e_z a_i_dot``.
    """
    phi, theta, psi = sym.q[:3]
    phd, thd, psd, xd, yd = sym.qd[:5]
    sf, cf = sp.sin(phi), sp.cos(phi)
    st, ct = sp.sin(theta), sp.cos(theta)
    sp_, cp = sp.sin(psi), sp.cos(psi)
    W_w = sp.Matrix([thd * cf + psd * sf * st, thd * sf - psd * cf * st, phd + psd * ct])
    B_w = sp.Matrix([phd * sp_ * st + thd * cp, phd * cp * st - thd * sp_, phd * ct + psd])
    W_v_centre = sp.Matrix([xd, yd, 0])
    B_v_centre = tf.W_R_B.T * W_v_centre
    B_v_rel, B_v_bob, B_w_pend = [], [], []
    for i in range(4):
        a, ad = sym.alpha[i], sym.alpha_d[i]
        dB_p = tf.B_p[i].diff(a)  # = B_axis_i x B_p_i
        rel = B_w.cross(tf.B_p[i]) + dB_p * ad
        B_v_rel.append(rel)
        B_v_bob.append(B_v_centre + rel)
        B_w_pend.append(B_w + tf.B_axis[i] * ad)
    return Velocities(W_w, B_w, W_v_centre, B_v_centre, tuple(B_v_bob), tuple(B_w_pend),
                      tuple(B_v_rel))


@dataclass(frozen=True)
class KineticTerm:
    """One kinetic-energy term ``1/2 coeff |u|^2`` with ``u`` linear in qd, expressed in B.

    ``W_R_B u`` is either the derivative of a world position or an angular velocity met by an
    isotropic inertia, so that ``V = coeff J^T (Jdot qd + B_w x u)`` exactly (module docstring).
    """

    name: str
    coeff: sp.Expr
    u: sp.Matrix
    equation: str


@dataclass(frozen=True)
class Energies:
    """Result of :func:`energies` (Eq. 19-27)."""

    variant: str
    K: sp.Expr  # total kinetic energy, as printed (Eq. 24)
    U: sp.Expr  # total potential energy (Eq. 27)
    terms: tuple = field(default_factory=tuple)  # KineticTerm decomposition of K_total - K_s_t
    K_shell_translation: sp.Expr = sp.S(0)


def energies(sym: Symbols, tf: Transforms, vel: Velocities, variant: str) -> Energies:
    """Kinetic and potential energies, Eq. 19-27.

    * Eq. 19: shell translation ``1/2 M (xd^2 + yd^2)``.
    * Eq. 20: bob translation ``1/2 m |v_i|^2`` (printed with M: an erratum; m is meant).
    * Eq. 21: shell rotation ``1/2 I_s |B_w|^2`` (isotropic ``I_s``).
    * Eq. 22-23 (``paper_literal`` only): ``K_i_r = 1/2 B_w_i^T (B_R_i iI_i B_R_i^T) B_w_i`` with
      ``iI_i = m [[Y^2+Z^2, -XY, -XZ], [-XY, X^2+Z^2, -YZ], [-XZ, -YZ, X^2+Y^2]]``,
      ``X = r_p cos a_i, Y = r_p sin a_i, Z = r_m``.
      Reading of the frames: X, Y, Z are the bob's coordinates in motor frame i (Eq. 3), so the
      tensor is expressed in motor frame i, and ``B_i_T`` is the fixed mounting rotation
      ``B_R_i`` (without ``Rz(a_i)``; with it the bob's angle would be counted twice);
      ``B_w_i`` is the body-frame angular velocity of pendulum i (Eq. 14). The 4x4 padding of
      Eq. 22 (zero last row and column) drops the translation of ``B_i_T``. Then
      ``B_R_i iI_i B_R_i^T = m (|B_p_i|^2 I - B_p_i B_p_i^T)``: the point mass's inertia about
      the shell centre, and ``K_i_r = 1/2 m |B_w_i x B_p_i|^2`` = the energy of the bob's motion
      relative to the centre, which Eq. 20 already counts. The variant double counts it and is
      expected to disagree with the physics engines; it is kept on purpose.
    * ``corrected``: instead of Eq. 22-23, ``1/2 I_b |B_w_i|^2``: a tiny isotropic ball of inertia
      ``I_b`` about the bob's own centre, rigidly attached to pendulum i.
    * Eq. 25-27: ``U = sum_i m g (W_z_i - R)``. Eq. 25 sets the shell's potential to zero, i.e.
      heights are measured from the horizontal plane through the centre; an engine that measures
      from the ground has ``U_engine = U + (M + 4 m) g R``.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant: {variant!r} is not one of {VARIANTS}")
    P = sym.params
    M, m, I_s, I_b, R, g = P["M"], P["m"], P["I_s"], P["I_b"], P["R"], P["g"]
    xd, yd = sym.qd[3], sym.qd[4]
    half = sp.Rational(1, 2)
    K_st = half * M * (xd**2 + yd**2)
    terms = [KineticTerm("shell_rotation", I_s, vel.B_w, "Eq. 21")]
    K = K_st + half * I_s * vel.B_w.dot(vel.B_w)
    for i in range(4):
        terms.append(KineticTerm(f"bob{i + 1}_translation", m, vel.B_v_bob[i], "Eq. 20"))
        K += half * m * vel.B_v_bob[i].dot(vel.B_v_bob[i])
        if variant == "corrected":
            terms.append(KineticTerm(f"bob{i + 1}_spin", I_b, vel.B_w_pend[i], "bob inertia"))
            K += half * I_b * vel.B_w_pend[i].dot(vel.B_w_pend[i])
        else:
            X, Y, Z = tf.i_p[i]
            i_I = m * sp.Matrix(
                [
                    [Y**2 + Z**2, -X * Y, -X * Z],
                    [-X * Y, X**2 + Z**2, -Y * Z],
                    [-X * Z, -Y * Z, X**2 + Y**2],
                ]
            )
            B_I = tf.B_R[i] * i_I * tf.B_R[i].T
            w = vel.B_w_pend[i]
            K += half * (w.T * B_I * w)[0, 0]
            # Same energy as 1/2 m |B_w_i x B_p_i|^2 = 1/2 m |B_v_rel_i|^2 (docstring); that form
            # is integrable (the derivative of W_R_B B_p_i), which gives V exactly.
            terms.append(KineticTerm(f"bob{i + 1}_rotation_eq22", m, vel.B_v_rel[i], "Eq. 22-23"))
    U = sum((m * g * (tf.W_p[i][2] - R) for i in range(4)), sp.S(0))
    return Energies(variant, K, U, tuple(terms), K_st)


@dataclass(frozen=True)
class Constraints:
    """Result of :func:`constraints` (Eq. 28-30)."""

    f: sp.Matrix  # (2,) f1, f2 (linear in qd)
    A: sp.Matrix  # (2, 9) with A qd = f
    Adot_qd: sp.Matrix  # (2,) qd^T (da_j/dq) qd (Eq. 33)
    F: sp.Matrix  # (9,) generalized forces (Eq. 30)


def constraints(sym: Symbols, vel: Velocities) -> Constraints:
    """Rolling without slipping and generalized forces, Eq. 28-30 (and the Eq. 33 drift term).

    * Eq. 28: ``f1 = xd - R W_w_y = 0``; Eq. 29: ``f2 = yd + R W_w_x = 0``.
    * Eq. 30: ``a_j = df_j/dqd`` (rows of A); ``F = [0, 0, 0, -b_roll xd, -b_roll yd,
      tau_i - b_motor a_i_dot]`` (the damping terms read with their velocity factor).
    * Eq. 33: ``d f_j/dt = a_j^T qdd + qd^T (da_j/dq) qd``; returns the second term.
    """
    R = sym.params["R"]
    xd, yd = sym.qd[3], sym.qd[4]
    f = sp.Matrix([xd - R * vel.W_w[1], yd + R * vel.W_w[0]])
    A = f.jacobian(sym.qd)
    Aqd = A * sp.Matrix(sym.qd)
    Adot_qd = sp.Matrix(
        [sum((Aqd[j].diff(sym.q[l]) * sym.qd[l] for l in range(9)), sp.S(0)) for j in range(2)]
    )
    Fs = sym.forces
    F = sp.Matrix(
        [0, 0, 0, -Fs["b_roll"] * xd, -Fs["b_roll"] * yd]
        + [Fs[f"tau{i + 1}"] - Fs["b_motor"] * sym.alpha_d[i] for i in range(4)]
    )
    return Constraints(f, A, Adot_qd, F)


@dataclass(frozen=True)
class EquationsOfMotion:
    """Result of :func:`equations_of_motion` (Eq. 15-18): M qdd + V + G = A^T lambda + F."""

    M: sp.Matrix  # (9, 9)
    V: sp.Matrix  # (9,)
    G: sp.Matrix  # (9,)


def mass_matrix(sym: Symbols, en: Energies) -> sp.Matrix:
    """Eq. 18: ``M_kj = d(dK/dqd_k)/dqd_j``, taken literally from the printed K (Eq. 24)."""
    p = [en.K.diff(v) for v in sym.qd]
    Mm = sp.zeros(9, 9)
    for k in range(9):
        for j in range(k, 9):
            Mm[k, j] = p[k].diff(sym.qd[j])
            Mm[j, k] = Mm[k, j]
    return Mm


def mass_matrix_from_terms(sym: Symbols, en: Energies) -> sp.Matrix:
    """M assembled as ``M_shell_translation + sum_terms coeff J^T J`` (same as Eq. 18).

    Equal to :func:`mass_matrix` (for paper_literal through the identity
    ``w^T (|p|^2 I - p p^T) w = |w x p|^2``); shorter expressions, used for code generation.
    """
    M = sym.params["M"]
    Mm = sp.zeros(9, 9)
    Mm[3, 3] = M
    Mm[4, 4] = M
    for term in en.terms:
        J = term.u.jacobian(sym.qd)
        for k in range(9):
            for j in range(k, 9):
                entry = term.coeff * J[:, k].dot(J[:, j])
                if entry != 0:
                    Mm[k, j] += entry
    for k in range(9):
        for j in range(k + 1, 9):
            Mm[j, k] = Mm[k, j]
    return Mm


def coriolis(sym: Symbols, vel: Velocities, en: Energies) -> sp.Matrix:
    """Eq. 18: ``V = Mdot qd - dK/dq``, through ``V = sum_terms c J^T (Jdot qd + B_w x u)``.

    See the module docstring for why this is exact; :func:`coriolis_brute_force` is the literal
    formula, for verification.
    """
    V = sp.zeros(9, 1)
    for term in en.terms:
        J = term.u.jacobian(sym.qd)
        bias = sp.zeros(3, 1)
        for l in range(9):
            d = term.u.diff(sym.q[l])
            if d != sp.zeros(3, 1):
                bias += d * sym.qd[l]
        bias += vel.B_w.cross(term.u)
        for k in range(9):
            col = J[:, k]
            if col != sp.zeros(3, 1):
                V[k] += term.coeff * col.dot(bias)
    return V


def coriolis_brute_force(sym: Symbols, Mm: sp.Matrix) -> sp.Matrix:
    """Eq. 18 literally: ``V_k = sum_j (dM_kj/dq . qd) qd_j - 1/2 qd^T (dM/dq_k) qd`` (slow)."""
    qd = sym.qd
    dM = {l: Mm.diff(sym.q[l]) for l in range(9)}
    qdv = sp.Matrix(qd)
    V = sp.zeros(9, 1)
    for k in range(9):
        Mdot_row = sum((dM[l][k, :] * qd[l] for l in range(9)), sp.zeros(1, 9))
        V[k] = (Mdot_row * qdv)[0, 0] - sp.Rational(1, 2) * (qdv.T * dM[k] * qdv)[0, 0]
    return V


def gravity(sym: Symbols, en: Energies) -> sp.Matrix:
    """Eq. 18: ``G = dU/dq``."""
    return sp.Matrix([en.U.diff(v) for v in sym.q])


def equations_of_motion(sym: Symbols, vel: Velocities, en: Energies) -> EquationsOfMotion:
    """Eq. 15-18: M (from the kinetic terms), V (structured, exact) and G."""
    return EquationsOfMotion(mass_matrix_from_terms(sym, en), coriolis(sym, vel, en),
                             gravity(sym, en))


@dataclass(frozen=True)
class Contact:
    """Terms of the normal ground force (not in the paper; for the unilateral contact check).

    ``N = (M + 4 m) g + Jz . qdd + hz``, from Newton's law for the vertical motion of the centre
    of mass: ``Jz = m sum_i dz_i/dq``, ``hz = m sum_i qd^T (d^2 z_i/dq^2) qd``.
    """

    Jz: sp.Matrix  # (9,)
    hz: sp.Expr


def contact(sym: Symbols, tf: Transforms) -> Contact:
    """Vertical CoM acceleration terms: ``(M + 4m) z_com_dd = sum_i m z_i_dd = Jz qdd + hz``."""
    m = sym.params["m"]
    Jz = sp.zeros(9, 1)
    hz = sp.S(0)
    for i in range(4):
        z = tf.W_p[i][2]
        grad = [z.diff(v) for v in sym.q]
        for k in range(9):
            Jz[k] += m * grad[k]
        zd = sum((grad[k] * sym.qd[k] for k in range(9)), sp.S(0))
        hz += m * sum((zd.diff(sym.q[l]) * sym.qd[l] for l in range(9)), sp.S(0))
    return Contact(Jz, hz)


@dataclass(frozen=True)
class Derivation:
    """Everything the code generator needs for one variant."""

    variant: str
    sym: Symbols
    tf: Transforms
    vel: Velocities
    en: Energies
    con: Constraints
    eom: EquationsOfMotion
    contact: Contact


def derive(variant: str) -> Derivation:
    """Run all steps for one variant."""
    sym = coordinates()
    tf = transforms(sym)
    vel = velocities(sym, tf)
    en = energies(sym, tf, vel, variant)
    con = constraints(sym, vel)
    eom = equations_of_motion(sym, vel, en)
    return Derivation(variant, sym, tf, vel, en, con, eom, contact(sym, tf))
