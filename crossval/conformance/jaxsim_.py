"""jaxsim (JAX, differentiable) through the oracle.

jaxsim reads models through rod, whose URDF path runs the ``gz sdf`` executable (SDFormat);
neither PyPI nor this machine's Debian ships it, so :func:`urdf_to_sdf` writes the committed
floating-base URDF (``models/urdf/four_pendulum_sphere.urdf``) as SDF 1.10 (each child link at
its parent joint's frame, the joint at the URDF origin relative to its parent link, the axis in
the joint frame: the URDF's own meaning), and ``JaxSimModel.build_from_model_description``
reads that text. The shell, the root link with no parent joint, is the floating base. Its
velocity is nu = [v (3), omega (3), s_dot (4)], linear first, in the ``VelRepr`` of the data.

Measured (tests/test_conformance_libraries.py): in each of jaxsim's three representations its
``free_floating_mass_matrix`` equals the reference when mapped with that representation's own
T (conformance.maps): ``VelRepr.Mixed`` is [W_v, W_omega] ("mixed"), ``VelRepr.Body`` is
[B_v, B_omega] ("body"), ``VelRepr.Inertial`` is [p_dot + p x W_omega, W_omega] ("inertial");
every other pairing misses by 22 % or more. ``free_floating_bias_forces`` and
``free_floating_gravity_forces`` are h and g on the left-hand side (M nu_dot + h = tau): no
sign change. ``gravity=g`` (positive) builds a model with gravity (0, 0, -g). The rolling
constraint's rows come from ``js.link.jacobian`` of the shell in the data's representation.
Every quantity is one ``jax.jit`` function per representation, in float64 (jaxsim turns on
``jax_enable_x64`` at import).

``simulate(scenario, t)``: jaxsim's own contact on its default flat terrain (z = 0):
``SoftContacts`` (its default; Hunt-Crossley spring-damper per collidable point, a tangential
spring-damper for friction, saturated at the Coulomb cone) with
``estimate_good_contact_parameters`` at static friction 10 and maximum penetration 1e-4 R
asked (it returns the stiffness m g / delta^1.5 = 1.96e7 clipped, silently, to its
MAX_STIFFNESS 1e6: the steady penetration is (m g / K)^(2/3) = 7.3e-4 R; damping
2 sqrt(K m)), jaxsim's default integrator (``SemiImplicitEuler``) at dt 1e-4, the scenario's
constant torques as ``joint_force_references``. jaxsim's collision sphere is not a
sphere: rod's parser replaces it by ``JAXSIM_COLLISION_SPHERE_POINTS`` points (default 50)
spread on its surface by a Fibonacci lattice; the ball rolls on those points as a polyhedron.
``sphere_points`` sets that number (the adapter sets the variable while jaxsim parses). The
centre starts at height R (every scenario's start has a lattice point at the bottom).
Measured over the quick horizon (0.5 s): every scenario leaves the contact tier (1e-3) by
0.01 s; double_half's worst error is 0.079 at 50 points, 0.037 at 400, 0.014 at 3200, and the
oracle's time-step study finds it independent of dt (order 0.00 over 1e-4, 5e-5, 2.5e-5 s):
the polyhedron, not the integrator. Over the whole horizon (5 s, lift-off for paper_single at
1.37 s) the grade leaves the qualitative tier (1e-1) at 0.53 s (double_half; worst 3.14, an
angle, at 3.56 s) and 0.51 s (paper_single; worst 0.38).

``simulate_locked`` (the known answers): ``js.model.reduce`` with no joint kept lumps the
pendulums into the shell; tilted gravity is jaxsim's vertical gravity plus the horizontal part
as a force at the centre of mass. Measured (full checks, qualitative tier): straight_line 0.30
(the spin drifts), slope 0.46 (acceleration 0.93 against 0.64: near the sliding body's
g sin(beta) = 0.98), sliding 0.52 (t* 0.030 s against 0.020 s): no case within the qualitative
tier; the rocking and routh cases (2e-3 rad, sub-point-spacing motions) were not run.
``closed_loop_plant``: the same model as ``simulate`` held open for crossval's closed loop
(the line scenario over 0.2 s: path 7.4e-5, encoders 1.2e-4, the accelerometer off by 9.7).

jaxsim 0.9.0's ``potential_energy`` has the wrong sign: it is m W_z_CoM ``model.gravity`` with
``model.gravity`` stored as -g, so U = -m g z_CoM and ``mechanical_energy`` = K - m g z_CoM
(its gravity forces are right). ``energy`` reports jaxsim's own ``mechanical_energy``; the
oracle's energy check fails on it.
"""

from __future__ import annotations

import contextlib
import functools
import os
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from crossval.conformance import maps
from crossval.conformance.base import FloatingBaseAdapter, step_gaps
from crossval.errors import ParameterError
from crossval.foundations import conventions as cv
from crossval.foundations.params import PAPER, RobotParams
from crossval.foundations.scenarios import get_scenario
from crossval.models import model_path

JOINTS = [f"pendulum_{i}" for i in range(1, 5)]
#: conformance.maps representation -> jaxsim's VelRepr member name
JAXSIM_REPRESENTATIONS = {"mixed": "Mixed", "body": "Body", "inertial": "Inertial"}
#: simulate's settings: static friction coefficient, maximum penetration asked (R), time step (s)
FRICTION = 10.0
MAX_PENETRATION = 1e-4
DT = 1e-4
#: jaxsim's own default number of collidable points on a sphere (JAXSIM_COLLISION_SPHERE_POINTS)
DEFAULT_SPHERE_POINTS = 50


def version() -> str:
    from importlib.metadata import version as v
    return v("jaxsim")


def _pose(el, relative_to: str | None = None) -> str:
    o = None if el is None else el.find("origin")
    xyz = "0 0 0" if o is None else o.get("xyz", "0 0 0")
    rpy = "0 0 0" if o is None else o.get("rpy", "0 0 0")
    rel = f' relative_to="{relative_to}"' if relative_to else ""
    return f"<pose{rel}>{xyz} {rpy}</pose>"


def _link_sdf(link, parent_joint: str | None) -> str:
    name = link.get("name")
    out = [f'<link name="{name}">']
    if parent_joint:
        out.append(f'<pose relative_to="{parent_joint}">0 0 0 0 0 0</pose>')
    inertial = link.find("inertial")
    if inertial is not None:
        inertia = inertial.find("inertia")
        out.append("<inertial>" + _pose(inertial)
                   + f'<mass>{inertial.find("mass").get("value")}</mass><inertia>'
                   + "".join(f"<{k}>{inertia.get(k)}</{k}>"
                             for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"))
                   + "</inertia></inertial>")
    for i, col in enumerate(link.findall("collision")):
        sphere = col.find("geometry/sphere")
        if sphere is None:
            raise ParameterError(f"link {name!r}: only sphere collisions are written")
        out.append(f'<collision name="{name}_collision_{i}">{_pose(col)}<geometry><sphere>'
                   f'<radius>{sphere.get("radius")}</radius></sphere></geometry></collision>')
    return "".join(out) + "</link>"


def _joint_sdf(joint) -> str:
    parent, child = joint.find("parent").get("link"), joint.find("child").get("link")
    lim, dyn = joint.find("limit"), joint.find("dynamics")
    limit = "" if lim is None else "<limit>" + "".join(
        f"<{k}>{lim.get(k)}</{k}>" for k in ("lower", "upper", "effort", "velocity")) + "</limit>"
    # rod drops every joint of the model when a <dynamics> lacks the spring elements
    damping = "0" if dyn is None else dyn.get("damping", "0")
    friction = "0" if dyn is None else dyn.get("friction", "0")
    dynamics = ("<dynamics><spring_reference>0</spring_reference><spring_stiffness>0"
                f"</spring_stiffness><damping>{damping}</damping><friction>{friction}</friction>"
                "</dynamics>")
    return (f'<joint name="{joint.get("name")}" type="{joint.get("type")}">'
            f"{_pose(joint, parent)}<parent>{parent}</parent><child>{child}</child>"
            f'<axis><xyz>{joint.find("axis").get("xyz")}</xyz>{limit}{dynamics}</axis></joint>')


def urdf_to_sdf(path) -> str:
    """The URDF at ``path`` (links with inertials and sphere collisions, joints with origins,
    axes, limits and dynamics) as an SDF 1.10 model string with the same frames."""
    root = ET.parse(str(path)).getroot()
    parent_joint = {j.find("child").get("link"): j.get("name") for j in root.findall("joint")}
    links = "".join(_link_sdf(link, parent_joint.get(link.get("name")))
                    for link in root.findall("link"))
    joints = "".join(_joint_sdf(j) for j in root.findall("joint"))
    return f'<sdf version="1.10"><model name="{root.get("name")}">{links}{joints}</model></sdf>'


@contextlib.contextmanager
def _sphere_points(n: int):
    old = os.environ.get("JAXSIM_COLLISION_SPHERE_POINTS")
    os.environ["JAXSIM_COLLISION_SPHERE_POINTS"] = str(int(n))
    try:
        yield
    finally:
        if old is None:
            del os.environ["JAXSIM_COLLISION_SPHERE_POINTS"]
        else:
            os.environ["JAXSIM_COLLISION_SPHERE_POINTS"] = old


@functools.lru_cache(maxsize=4)
def _model(path: str, g: float, sphere_points: int, dt: float | None):
    """jaxsim's model of the URDF at ``path`` (gravity (0, 0, -g)); ``dt`` (s) not None: with
    simulate's soft contact and friction, time step dt."""
    import jaxsim.api as js
    from jaxsim.rbda.contacts import SoftContacts

    with _sphere_points(sphere_points):
        model = js.model.JaxSimModel.build_from_model_description(
            model_description=urdf_to_sdf(path), gravity=g, time_step=DT if dt is None else dt,
            contact_model=None if dt is None else SoftContacts.build())
    if dt is not None:
        params = js.contact.estimate_good_contact_parameters(
            model, standard_gravity=g, static_friction_coefficient=FRICTION,
            max_penetration=MAX_PENETRATION)
        with model.editable(validate=True) as model:
            model.contact_params = params
    return model



class JaxsimImplementation(FloatingBaseAdapter):
    """The robot of the committed floating-base URDF as a jaxsim model."""

    name = "jaxsim"
    kind = "contact"
    friction = FRICTION

    def __init__(self, representation: str = "mixed", params: RobotParams = PAPER, *,
                 urdf=None, mapped_as: str | None = None, tdot: bool = True,
                 sphere_points: int = DEFAULT_SPHERE_POINTS):
        import jax
        import jaxsim
        import jaxsim.api as js

        self.jax, self.js = jax, js
        self.representation = representation
        super().__init__(params, mapped_as=mapped_as, tdot=tdot)
        self.path = str(Path(urdf or model_path("urdf", params)).resolve())
        self.sphere_points = int(sphere_points)
        self.model = _model(self.path, params.g, self.sphere_points, None)
        self.vel_repr = getattr(jaxsim.VelRepr, JAXSIM_REPRESENTATIONS[representation])
        names = list(self.model.joint_names())
        self.joint_index = np.array([names.index(j) for j in JOINTS])
        self.shell_index = js.link.name_to_idx(self.model, link_name="shell")
        self._kin = jax.jit(self._kinematics)

    def total_mass(self) -> float:
        return float(self.js.model.total_mass(self.model))

    def base_link(self) -> str:
        return self.model.base_link()

    def _kinematics(self, pos, quat, s, v_base, sd):
        js = self.js
        data = js.data.JaxSimModelData.build(
            model=self.model, base_position=pos, base_quaternion=quat, joint_positions=s,
            base_linear_velocity=v_base[:3], base_angular_velocity=v_base[3:],
            joint_velocities=sd, velocity_representation=self.vel_repr)
        return (js.model.free_floating_mass_matrix(self.model, data),
                js.model.free_floating_bias_forces(self.model, data),
                js.model.free_floating_gravity_forces(self.model, data),
                js.link.jacobian(self.model, data, link_index=self.shell_index),
                js.model.mechanical_energy(self.model, data))

    def _call(self, H, alpha, nu):
        nu = np.zeros(10) if nu is None else np.asarray(nu, dtype=float)
        s = np.zeros(4)
        s[self.joint_index] = alpha
        sd = np.zeros(4)
        sd[self.joint_index] = nu[6:]
        out = self._kin(H[:3, 3], cv.matrix_to_quat_wxyz(H[:3, :3]), s, nu[:6], sd)
        P = np.zeros((10, 10))  # jaxsim's velocity = P nu
        P[:6, :6] = np.eye(6)
        P[6 + self.joint_index, 6 + np.arange(4)] = 1.0
        M, h, g, J, E = (np.asarray(x) for x in out)
        return P.T @ M @ P, P.T @ h, P.T @ g, J @ P, float(E)

    def library_terms(self, H, alpha, nu):
        M, h, g, _, _ = self._call(H, alpha, nu)
        return M, (None if nu is None else h), g

    def library_contact_rows(self, H, alpha):
        J = self._call(H, alpha, None)[3]
        if J.shape != (6, 10):
            raise RuntimeError(f"jaxsim's shell Jacobian is {J.shape}, not (6, 10)")
        J_p, J_w = maps.frame_twist_to_world(self.representation, H, J)
        return maps.contact_rows(J_p, J_w, self.params.R)

    def library_energy(self, H, alpha, nu):
        return self._call(H, alpha, nu)[4]

    def _stepper(self, model, n_steps: int):
        """A jitted function: (data, tau) -> data after n_steps of jaxsim's js.model.step."""
        jax, js = self.jax, self.js

        def run(data, tau):
            def body(d, _):
                return js.model.step(model, d, joint_force_references=tau), None
            return jax.lax.scan(body, data, None, length=n_steps)[0]

        return jax.jit(run)

    def _paper_state(self, data) -> np.ndarray:
        H = np.asarray(data.base_transform)
        v = np.asarray(data.base_velocity)  # the data is in VelRepr.Mixed: [W_v, W_omega]
        s, sd = np.asarray(data.joint_positions), np.asarray(data.joint_velocities)
        q, qd = cv.floating_to_paper(H[:3, 3], H[:3, :3], v[:3], H[:3, :3].T @ v[3:6],
                                     s[self.joint_index], sd[self.joint_index])
        return np.concatenate([q, qd])

    def simulate(self, scenario: str, t, dt: float = DT) -> np.ndarray:
        """(len(t), 18) paper [q, qd] at the times t (s, from 0, multiples of dt) of a named
        scenario: the shell on jaxsim's flat terrain from the scenario's start (centre at
        height R), the pendulum torques held, jaxsim's soft contact and integrator at dt (s)."""
        import jaxsim

        js = self.js
        sc = get_scenario(scenario)
        R = self.params.R
        q0, qd0 = np.array(sc.q0, dtype=float), np.array(sc.qd0, dtype=float)
        q0[3:5] *= R
        qd0[3:5] *= R
        model = _model(self.path, self.params.g, self.sphere_points, float(dt))
        H = maps.base_pose(q0, R)
        nu = maps.velocity_map("mixed", q0, R) @ qd0
        s, sd = np.zeros(4), np.zeros(4)
        s[self.joint_index], sd[self.joint_index] = q0[5:], nu[6:]
        data = js.data.JaxSimModelData.build(
            model=model, base_position=H[:3, 3], base_quaternion=cv.matrix_to_quat_wxyz(H[:3, :3]),
            joint_positions=s, base_linear_velocity=nu[:3], base_angular_velocity=nu[3:6],
            joint_velocities=sd, velocity_representation=jaxsim.VelRepr.Mixed)
        tau = np.zeros(4)
        tau[self.joint_index] = sc.tau
        gaps = step_gaps(t, dt, "simulate")
        stepper = {n: self._stepper(model, int(n)) for n in set(gaps.tolist()) if n > 0}
        out = []
        for n in gaps:
            if n > 0:
                data = stepper[n](data, tau)
            out.append(self._paper_state(data))
        return np.array(out)

    def _locked_stepper(self, model, n_steps: int):
        """A jitted function: (data, f) -> data after n_steps, the world force f (3,) applied at
        the centre of mass of the one-link model every step (gravity's horizontal part)."""
        jax, js = self.jax, self.js
        import jax.numpy as jnp

        def run(data, f):
            def body(d, _):
                arm = js.com.com_position(model, d) - d.base_position
                wrench = jnp.concatenate([f, jnp.cross(arm, f)])[None, :]
                return js.model.step(model, d, link_forces=wrench), None
            return jax.lax.scan(body, data, None, length=n_steps)[0]

        return jax.jit(run)

    def simulate_locked(self, q0, qd0, t, gravity=None, dt: float = DT) -> np.ndarray:
        """(len(t), 18) paper [q, qd]: the robot with its pendulums held at q0[5:] (jaxsim's
        ``js.model.reduce`` with no joint kept: one lumped link) from (q0, qd0), under the world
        gravity vector ``gravity`` (None: (0, 0, -g)): its vertical part as jaxsim's gravity,
        its horizontal part as a force at the centre of mass (``link_forces``, mixed
        representation: at the link origin, world axes, with the moment of the arm)."""
        import jaxsim

        js = self.js
        R = self.params.R
        gvec = np.array([0.0, 0.0, -self.params.g] if gravity is None else gravity, dtype=float)
        q0, qd0 = np.asarray(q0, dtype=float), np.asarray(qd0, dtype=float)
        full = _model(self.path, -gvec[2], self.sphere_points, float(dt))
        with warnings.catch_warnings():  # reduce warns that it may reorder joints: none is kept
            warnings.filterwarnings("ignore", message="The joint order in the model description")
            model = js.model.reduce(full, considered_joints=(),
                                    locked_joint_positions=dict(zip(JOINTS, q0[5:].tolist())))
        H = maps.base_pose(q0, R)
        nu = maps.velocity_map("mixed", q0, R) @ qd0
        data = js.data.JaxSimModelData.build(
            model=model, base_position=H[:3, 3], base_quaternion=cv.matrix_to_quat_wxyz(H[:3, :3]),
            base_linear_velocity=nu[:3], base_angular_velocity=nu[3:6],
            velocity_representation=jaxsim.VelRepr.Mixed)
        f = float(js.model.total_mass(model)) * np.array([gvec[0], gvec[1], 0.0])
        gaps = step_gaps(t, dt, "simulate_locked")
        stepper = {n: self._locked_stepper(model, int(n)) for n in set(gaps.tolist()) if n > 0}
        out = []
        for n in gaps:
            if n > 0:
                data = stepper[n](data, f)
            Hk = np.asarray(data.base_transform)
            v = np.asarray(data.base_velocity)
            q, qd = cv.floating_to_paper(Hk[:3, 3], Hk[:3, :3], v[:3], Hk[:3, :3].T @ v[3:6],
                                         q0[5:], np.zeros(4))
            out.append(np.concatenate([q, qd]))
        return np.array(out)

    def closed_loop_plant(self, q0, qd0, *, dt: float = DT) -> JaxsimPlant:
        """The model at paper (q0, qd0), t = 0, for crossval's closed loop
        (:class:`crossval.engines.base.PlantBase`): simulate's contact, torques held between
        calls."""
        return JaxsimPlant(self, q0, qd0, dt)


class JaxsimPlant:
    """jaxsim's contact model stepped by ``js.model.step`` with ``joint_force_references = tau``
    (the PlantBase interface: advance, state, settings, close)."""

    name = "jaxsim"

    def __init__(self, impl: JaxsimImplementation, q0, qd0, dt: float):
        import jaxsim

        self.impl, self.dt = impl, float(dt)
        js, R = impl.js, impl.params.R
        q0, qd0 = np.asarray(q0, dtype=float), np.asarray(qd0, dtype=float)
        self.model = _model(impl.path, impl.params.g, impl.sphere_points, self.dt)
        H = maps.base_pose(q0, R)
        nu = maps.velocity_map("mixed", q0, R) @ qd0
        s, sd = np.zeros(4), np.zeros(4)
        s[impl.joint_index], sd[impl.joint_index] = q0[5:], nu[6:]
        self.data = js.data.JaxSimModelData.build(
            model=self.model, base_position=H[:3, 3],
            base_quaternion=cv.matrix_to_quat_wxyz(H[:3, :3]), joint_positions=s,
            base_linear_velocity=nu[:3], base_angular_velocity=nu[3:6], joint_velocities=sd,
            velocity_representation=jaxsim.VelRepr.Mixed)
        self._steppers: dict[int, object] = {}
        self._n = 0

    def advance(self, tau, duration: float) -> None:
        n = int(round(duration / self.dt))
        if n < 1 or abs(n * self.dt - duration) > 1e-9 * duration:
            raise ParameterError(f"jaxsim plant: duration {duration!r} s is not a whole number of "
                             f"its steps dt = {self.dt:g} s")
        if n not in self._steppers:
            self._steppers[n] = self.impl._stepper(self.model, n)
        torques = np.zeros(4)
        torques[self.impl.joint_index] = np.asarray(tau, dtype=float)
        self.data = self._steppers[n](self.data, torques)
        self._n += n

    def state(self):
        from crossval.foundations.conventions import FloatingState

        d, idx = self.data, self.impl.joint_index
        H = np.asarray(d.base_transform)
        v = np.asarray(d.base_velocity)  # VelRepr.Mixed: [W_v, W_omega]
        return FloatingState(self._n * self.dt, H[:3, 3], H[:3, :3], v[:3], H[:3, :3].T @ v[3:6],
                             np.asarray(d.joint_positions)[idx],
                             np.asarray(d.joint_velocities)[idx])

    def settings(self) -> dict:
        return {"contact": "SoftContacts", "friction": FRICTION, "dt": self.dt,
                "max_penetration": MAX_PENETRATION, "sphere_points": self.impl.sphere_points}

    def close(self) -> None:
        """Nothing to restore (the plant's model is its own)."""
