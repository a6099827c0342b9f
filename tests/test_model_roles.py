"""Models are chosen by capability (crossval.engines): the reference, the engines compared with
it, the closed loop's exact comparator, the planted model-file bugs' engines; the Lagrangian is
a registered model used through the adapter interface, with the same doubles as
crossval.lagrangian itself."""

from __future__ import annotations

import numpy as np
import pytest

from crossval import engines, lagrangian
from crossval.closedloop.plants import open_plant
from crossval.closedloop.scenarios import get_closed_loop_scenario, initial_state
from crossval.closedloop.study import assemble, model_run
from crossval.engines.base import Capabilities
from crossval.engines.lagrangian_ import LagrangianEngine, LagrangianPlant
from crossval.errors import ParameterError
from crossval.foundations.params import PAPER


def test_the_reference_is_the_model_declaring_it():
    ref = engines.reference_engine()
    assert ref == "lagrangian" and engines.capabilities(ref).reference
    assert engines.model_names()[0] == ref


def test_the_engines_are_every_other_registered_model_in_order():
    names = engines.engine_names()
    assert names[:4] == ("pinocchio", "mujoco", "pybullet", "drake")
    assert engines.reference_engine() not in names
    assert engines.model_names() == (engines.reference_engine(), *names)
    assert engines.reference_engine() not in engines.available_engines()


def test_an_unknown_engine_names_the_engines_only():
    with pytest.raises(ParameterError, match="known: pinocchio, mujoco, pybullet, drake") as e:
        engines.engine_class("nope")
    assert "lagrangian" not in str(e.value)


def test_the_closed_loop_comparator_is_pinocchio_when_it_ran_else_the_reference():
    assert engines.closed_loop_comparator() == "pinocchio"
    assert engines.closed_loop_comparator(["lagrangian", "pinocchio", "mujoco"]) == "pinocchio"
    assert engines.closed_loop_comparator(["lagrangian", "mujoco", "drake"]) == "lagrangian"
    assert engines.closed_loop_comparator(["mujoco", "not_registered"]) == "lagrangian"
    assert engines.closed_loop_comparator([]) == "lagrangian"


def test_capability_queries():
    assert engines.engines_declaring("model_file_mutations") == ("pinocchio", "mujoco")
    assert engines.declares("lagrangian", "gimbal_lock")
    assert not engines.declares("pinocchio", "gimbal_lock")
    assert not engines.declares("not_registered", "closed_loop")
    assert engines.as_model("lagrangian", PAPER).name == "lagrangian"
    adapter = LagrangianEngine(PAPER)
    assert engines.as_model(adapter) is adapter


def test_the_reference_must_be_exact_and_roles_stay_out_of_the_engine_table():
    with pytest.raises(ValueError, match="reference must be exact"):
        Capabilities(contact=True, friction=1.0, reference=True)
    recorded = Capabilities(exact_rolling=True, reference=True, gimbal_lock=True,
                            model_file_mutations=True).recorded()
    assert not {"reference", "gimbal_lock", "model_file_mutations", "notes"} & set(recorded)
    assert list(recorded)[:3] == ["mass_matrix", "bias", "exact_rolling"]


def test_the_adapter_simulates_as_the_lagrangian_itself():
    q0 = np.array([0.1, 1.2, -0.3, 0.0, 0.0, 0.2, -0.1, 0.4, 0.0])
    qd0 = np.zeros(9)
    kw = dict(n_samples=21, locked=True, gravity=(0.3, 0.0, -9.81))
    a = LagrangianEngine(PAPER).simulate((q0, qd0), 0.3, **kw)
    b = lagrangian.simulate((q0, qd0), 0.3, params=PAPER, **kw)
    assert a.source == b.source == "lagrangian"
    assert np.array_equal(a.q, b.q) and np.array_equal(a.qd, b.qd)
    assert a.settings == b.settings
    free = LagrangianEngine(PAPER).simulate("paper_single", 0.2, n_samples=11)
    assert np.array_equal(free.q, lagrangian.simulate("paper_single", 0.2, n_samples=11).q)


def test_the_adapter_plant_is_the_lagrangian_plant():
    q0, qd0, _ = initial_state(get_closed_loop_scenario("line"), PAPER)
    plant = open_plant("lagrangian", PAPER, q0, qd0)
    direct = LagrangianPlant(PAPER, q0, qd0)
    for p in (plant, direct):
        p.advance(np.array([0.1, 0.0, -0.1, 0.0]), 0.01)
    assert isinstance(plant, LagrangianPlant)
    assert np.array_equal(plant._y, direct._y) and plant.nfev == direct.nfev
    with pytest.raises(ParameterError, match="lagrangian plant: no options"):
        open_plant("lagrangian", PAPER, q0, qd0, dt=1e-4)


def test_a_closed_loop_run_by_name_or_adapter_is_the_same():
    by_name, _ = model_run("line", "lagrangian", "lagrangian", PAPER)
    by_adapter, _ = model_run("line", "lagrangian", LagrangianEngine(PAPER), PAPER)
    assert np.array_equal(by_name.W_p, by_adapter.W_p)
    out = assemble("line", {"lagrangian": (by_name, 1.0)})
    assert out["reference"] == "lagrangian"
