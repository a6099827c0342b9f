"""Drake's ``simulate(locked=..., gravity=...)``: pendulums held by Joint.Lock, a tilted gravity
through the plant's gravity field, and the refusals (the known-answer cases need both).

Bounds: TOLERANCE (bound, value measured on Drake 1.51.1 with TAMSI at dt = 1e-4, reason).
"""

import dataclasses

import numpy as np
import pytest

pytest.importorskip("pydrake")

from crossval import lagrangian
from crossval.engines import drake_ as dk
from crossval.engines.base import sample_grid
from crossval.foundations.params import PAPER
from tests.conftest import engine_for

ALPHA = 0.1  #: rad, the slope of the tilted-gravity cases
G_TILT = (PAPER.g * np.sin(ALPHA), 0.0, -PAPER.g * np.cos(ALPHA))
Q0 = np.array([0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.3, -0.4, 1.0, 2.0])
QD_ROLL = np.array([0.0, 0.0, -1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # toward +x at 1 R/s
REST = np.zeros(9)

#: name: (bound, measured, reason)
TOLERANCE = {
    # Joint.Lock removes the joints' velocities from the discrete step: a stays a(0) bit for bit
    "lock_drift": (0.0, 0.0, "TAMSI and SAP, 1-s roll at 1 R/s: max |a(t) - a(0)| is exactly 0"),
    # first order in dt: x(0.5) - x_L = 3.2e-5 at dt 1e-4, 1.6e-5 at 5e-5; y 2.1e-5; angles 1.6e-5
    "tilt_vs_lagrangian": (1e-4, 3.2e-5, "0.5-s locked roll from rest, gravity tilted by 0.1 rad"),
    # locked, no dissipation, no slip to speak of: K + U is kept; 1.3e-4 over 0.5 s (the potential
    # falls by 0.3 on the slope: a potential blind to the tilt would miss it 2000-fold)
    "tilt_energy": (1e-3, 1.3e-4, "max |E(t) - E(0)|, same run"),
}


def _bound(name):
    return TOLERANCE[name][0]


@pytest.fixture(scope="module")
def eng():
    return engine_for("drake")


@pytest.fixture(scope="module")
def tilted_roll(eng):
    return eng.simulate((Q0, REST), 0.5, n_samples=6, locked=True, gravity=G_TILT)


def test_lock_holds_the_pendulums_and_unlocks_after(eng):
    for approximation, t_end in (("tamsi", 1.0), ("sap", 0.2)):  # SAP: 4x the cost per step
        tr = eng.simulate((Q0, QD_ROLL), t_end, n_samples=11, locked=True,
                          approximation=approximation)
        drift = float(np.max(np.abs(tr.q[:, 5:] - Q0[5:])))
        assert drift <= _bound("lock_drift"), f"lock drift ({approximation}): {drift:g}"
        assert not np.any(tr.qd[:, 5:]) and not np.any(tr.work)
        assert tr.settings["lock"] == dk.LOCK_MECHANISM
        assert tr.q[-1, 3] > 0.5 * t_end, "the locked robot should roll on toward +x"
        rig = eng.contact_rig(dataclasses.replace(dk.ContactSettings(), dt=tr.settings["dt"],
                                                  approximation=approximation))
        assert not any(j.is_locked(rig.plant_context) for j in rig.joints)
    free = eng.simulate((Q0, QD_ROLL), 0.2, n_samples=3)
    assert free.settings["lock"] == dk.NO_LOCK
    assert np.max(np.abs(free.q[:, 5:] - Q0[5:])) > 0.1, "an unlocked run must move a"


def test_tilted_locked_roll_agrees_with_the_lagrangian(eng, tilted_roll):
    ref = lagrangian.simulate((Q0, REST), 0.5, n_samples=6, locked=True, gravity=G_TILT)
    err = float(np.max(np.abs(tilted_roll.q[:, :5] - ref.q[:, :5])))
    assert err <= _bound("tilt_vs_lagrangian"), f"q[:5] mismatch (drake, tilted): {err:g}"
    assert tilted_roll.settings["gravity"] == list(G_TILT)
    # the tilt is what moves it: the same start on level ground goes elsewhere
    level = eng.simulate((Q0, REST), 0.5, n_samples=6, locked=True)
    assert abs(level.q[-1, 3] - tilted_roll.q[-1, 3]) > 100 * _bound("tilt_vs_lagrangian")
    assert level.settings["gravity"] == [0.0, 0.0, -PAPER.g]


def test_tilted_energy_uses_the_tilted_potential(eng, tilted_roll):
    drift = float(np.max(np.abs(tilted_roll.energy - tilted_roll.energy[0])))
    assert drift <= _bound("tilt_energy"), f"energy drift (drake, tilted): {drift:g}"
    # Drake's potential is -sum_b m_b g_W . p_b exactly, and the start depth is M g cos(a) / k
    rig = eng.contact_rig()
    try:
        eng._reset(rig, Q0, REST, True, np.array(G_TILT))
        p, c = rig.plant, rig.plant_context
        bodies = [rig.shell] + [j.child_body() for j in rig.joints]
        U = sum(-b.get_mass(c) * np.dot(G_TILT, p.EvalBodyPoseInWorld(c, b)
                                         @ b.CalcCenterOfMassInBodyFrame(c)) for b in bodies)
        assert p.CalcPotentialEnergy(c) == pytest.approx(U, rel=1e-14, abs=1e-14)
        depth = PAPER.R - p.EvalBodyPoseInWorld(c, rig.shell).translation()[2]
        assert depth == pytest.approx(PAPER.total_mass * -G_TILT[2]
                                      / rig.settings.combined_stiffness, rel=1e-9)
    finally:
        for j in rig.joints:
            j.Unlock(rig.plant_context)
        rig.plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -PAPER.g])


def test_gravity_after_finalize_equals_gravity_before(eng, monkeypatch):
    """The cached rig gets g_W after Finalize; a rig built with g_W gives the same doubles."""
    ts, steps, h = sample_grid(0.2, 3, dk.DEFAULT_DT)
    real = dk._named

    def named_then_tilt(plant, path, kind, name):  # runs between the default gravity and Finalize
        if not plant.is_finalized():
            plant.mutable_gravity_field().set_gravity_vector(G_TILT)
        return real(plant, path, kind, name)

    monkeypatch.setattr(dk, "_named", named_then_tilt)
    rig = dk.build_contact_rig(eng.floating_path, eng.params,
                               dataclasses.replace(dk.ContactSettings(), dt=h), [])
    monkeypatch.undo()
    before = eng._run(rig, "custom", Q0, REST, np.zeros(4), ts, steps, True, None)
    after = eng.simulate((Q0, REST), 0.2, n_samples=3, locked=True, gravity=G_TILT)
    for field in ("q", "qd", "energy", "normal_force", "height"):
        assert np.array_equal(getattr(before, field), getattr(after, field)), field


def test_default_path_unchanged(eng):
    """gravity=None and gravity=(0, 0, -g) give the same doubles, before and after a tilted,
    locked run on the same cached rig."""
    args = ((Q0, QD_ROLL), 0.1)
    first = eng.simulate(*args, n_samples=3)
    tilted = eng.simulate((Q0, REST), 0.05, n_samples=2, locked=True, gravity=G_TILT)
    rig = eng.contact_rig(dataclasses.replace(dk.ContactSettings(), dt=tilted.settings["dt"]))
    assert list(rig.plant.gravity_field().gravity_vector()) == [0.0, 0.0, -PAPER.g]
    explicit = eng.simulate(*args, n_samples=3, gravity=(0.0, 0.0, -PAPER.g))
    again = eng.simulate(*args, n_samples=3)
    for tr in (explicit, again):
        for field in ("q", "qd", "energy", "work", "normal_force", "tangential_force", "height"):
            assert np.array_equal(getattr(first, field), getattr(tr, field)), field
    assert first.settings["gravity"] == [0.0, 0.0, -PAPER.g] and first.settings["lock"] == "none"


# the refusals (qd0, tau, locked, gravity) are tested for every contact engine, Drake included,
# in tests/test_locked_contact.py::test_refusals_name_the_argument
