"""The plan's checker (coupling/plan.py) against its rules: fields from the registry
(core/fields.py), per-step fields written before they are read, phases in order."""
import inspect

import pytest

import coupling.band
import coupling.far_field
import coupling.impactor
import sph.artificial_stress
import sph.corrected_momentum
import sph.halo
import sph.stages
from core.errors import PlanError
from core.fields import FIELDS, PER_STEP, STATE, field_kind
from core.stages import PHASES, Stage
from coupling.plan import build_plan


def stage(name, phase, reads=(), writes=()):
    """A stage class of its own for each call (the checker reads only the declarations)."""
    return type(name, (Stage,), {"phase": phase, "reads": reads, "writes": writes})()


def test_a_stage_reading_an_unknown_field_is_refused():
    with pytest.raises(PlanError, match="Reader: unknown field 'velocty'"):
        build_plan([stage("Reader", "rates", reads=("velocty",))])


def test_a_stage_writing_an_unknown_field_is_refused():
    with pytest.raises(PlanError, match="unknown field 'dv_dtt'"):
        build_plan([stage("Writer", "rates", writes=("dv_dtt",))])


def test_a_per_step_field_read_before_any_stage_writes_it_is_refused():
    with pytest.raises(PlanError, match="Kick reads 'dv_dt' before any stage writes it"):
        build_plan([stage("Kick", "integrate", reads=("dv_dt",))])
    # a writer in a later phase does not help: the reader runs first
    with pytest.raises(PlanError, match="reads 'neighbours'"):
        build_plan([stage("Sweep", "state", reads=("neighbours",)),
                    stage("Search", "rates", writes=("neighbours",))])


def test_a_writer_in_an_earlier_phase_satisfies_the_reader_whatever_the_list_order():
    kick = stage("Kick", "integrate", reads=("dv_dt", "dt"))
    rates = stage("Rates", "rates", reads=("x", "v"), writes=("dv_dt",))
    cfl = stage("Cfl", "timestep", reads=("h", "c"), writes=("dt",))
    plan = build_plan([kick, rates, cfl])
    assert plan.stages == [cfl, rates, kick]


def test_state_fields_and_the_last_steps_values_need_no_writer():
    plan = build_plan([stage("Predict", "rates", reads=("v", "dv_dt@previous"), writes=("v_pred",))])
    assert plan.names() == ["Predict"]
    with pytest.raises(PlanError, match="only reads may name @previous"):
        build_plan([stage("Bad", "rates", writes=("dv_dt@previous",))])


def test_an_unknown_phase_is_refused():
    with pytest.raises(PlanError, match="unknown phase 'rate'"):
        build_plan([stage("Typo", "rate")])


def test_phases_sort_stably_and_the_plan_splits_at_the_step_size():
    a, b = stage("A", "rates"), stage("B", "neighbours")
    c, d = stage("C", "rates"), stage("D", "timestep")
    plan = build_plan([a, b, c, d])
    assert plan.stages == [b, d, a, c]
    assert plan.before_step_size() == [b, d] and plan.after_step_size() == [a, c]
    assert plan.first(type(c)) is c and plan.find(Stage) == plan.stages
    assert plan.describe() == ["[neighbours]", "  B", "[timestep]", "  D", "[rates]", "  A", "  C"]


def _stage_classes():
    modules = (sph.stages, sph.artificial_stress, sph.corrected_momentum, sph.halo,
               coupling.far_field, coupling.band, coupling.impactor)
    return {cls for mod in modules for _, cls in inspect.getmembers(mod, inspect.isclass)
            if issubclass(cls, Stage) and cls is not Stage}


def test_every_stage_declares_registered_fields_and_a_known_phase():
    classes = _stage_classes()
    assert len(classes) >= 25
    for cls in classes:
        assert cls.phase in PHASES, cls
        for f in (*cls.reads, *cls.writes):
            assert field_kind(f) is not None, (cls.__name__, f)


def test_the_registry_names_only_fields_some_stage_uses():
    """No stale entries: every registered field is read or written by a stage."""
    used = {f.partition("@")[0] for cls in _stage_classes() for f in (*cls.reads, *cls.writes)}
    assert set(FIELDS) - used == set()
    assert {kind for kind, _ in FIELDS.values()} == {STATE, PER_STEP}
