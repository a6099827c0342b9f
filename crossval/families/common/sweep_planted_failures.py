"""Planted bugs for the sweep (``mutation=``), so that tests can check that the sweep finds them.

Two kinds, neither tied to an engine's name here:

* an adapter mutant of :mod:`crossval.engines.adapter_mutants` (for example ``flipped_rolling_sign``,
  the no-slip constraint at +R e_z instead of -R e_z in the exact-rolling adapter): the engine
  it mutates is :func:`crossval.engines.adapter_mutants.mutant_engine`'s, the adapter
  :func:`crossval.engines.adapter_mutants.mutant`'s;
* ``bob_mass:<engine>``: that engine's model files written with bob mass 1.05 m (its adapter
  still told m), for any registered engine.

Only the mutated engine's adapter changes; the reference and the other engines run as usual.
"""

from __future__ import annotations

from crossval.errors import ParameterError
from crossval.foundations.params import RobotParams

#: Prefix of the model-file mutations: ``bob_mass:<engine>``.
BOB_MASS = "bob_mass:"
#: Bob mass written into the mutated engine's model files, relative to the true one.
MUTATION_MASS_FACTOR = 1.05


def adapter_mutants() -> tuple[str, ...]:
    """The adapter mutants' names (crossval.engines.adapter_mutants)."""
    from crossval.engines.adapter_mutants import mutant_names

    return mutant_names()


def describe_mutations() -> dict[str, str]:
    """Mutation name (or pattern) -> description, for help texts and error messages."""
    from crossval.checks.mistake_catalogue import MISTAKES
    from crossval.engines.adapter_mutants import mutant_engine

    out = {}
    for name in adapter_mutants():
        summary = MISTAKES[name].summary if name in MISTAKES else name
        out[name] = f"{summary} (in the {mutant_engine(name)} adapter)"
    out[BOB_MASS + "ENGINE"] = (f"ENGINE's model files written with bob mass "
                                f"{MUTATION_MASS_FACTOR:g} m")
    return out


def check_mutation(mutation: str | None) -> None:
    """ParameterError unless ``mutation`` is None, an adapter mutant or bob_mass:<engine> with a
    registered engine."""
    if mutation is None or mutation in adapter_mutants():
        return
    if isinstance(mutation, str) and mutation.startswith(BOB_MASS):
        from crossval.engines import engine_names

        if mutation[len(BOB_MASS):] in engine_names():
            return
        raise ParameterError(f"mutation: {mutation!r} names no registered engine; known: "
                             f"{', '.join(engine_names())}")
    raise ParameterError(f"mutation: unknown mutation {mutation!r}; known: "
                         f"{', '.join(describe_mutations())}")


def mutated_engine(mutation: str | None) -> str | None:
    """The engine a (valid) mutation plants its bug in; None for no mutation."""
    if mutation is None:
        return None
    if mutation.startswith(BOB_MASS):
        return mutation[len(BOB_MASS):]
    from crossval.engines.adapter_mutants import mutant_engine

    return mutant_engine(mutation)


def file_params(model_params: RobotParams, mutation: str | None) -> RobotParams:
    """The parameters the mutated engine's model files are written from."""
    if mutation is not None and mutation.startswith(BOB_MASS):
        return model_params.replace(m=model_params.m * MUTATION_MASS_FACTOR)
    return model_params


def is_adapter_mutant(mutation: str | None) -> bool:
    return mutation is not None and mutation in adapter_mutants()
