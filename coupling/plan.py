"""The plan: the stages a scene calls for, ordered by phase and checked.

Stages run in the order of core.stages.PHASES, keeping their relative order within a phase
(the order of the effects that added them, coupling/effects.py). Every field a stage reads
or writes must be in the registry core.fields.FIELDS; a per-step field (neighbours,
gradients, the step size, the new rates) must be written by an earlier stage of the same
step before a stage reads it; a state field (x, v, rho, ...) exists from the start. A read
"name@previous" is the value the last step left and needs no writer this step.
"""
from dataclasses import dataclass

from core.errors import PlanError
from core.fields import PER_STEP, field_kind
from core.stages import BEFORE_STEP_SIZE, PHASES


@dataclass
class Plan:
    """The ordered stages of a run."""
    stages: list

    def describe(self):
        """Lines for `crater check` and plan.txt: each phase and its stages."""
        lines, phase = [], None
        for st in self.stages:
            if st.phase != phase:
                phase = st.phase
                lines.append(f"[{phase}]")
            lines.append(f"  {st.describe()}")
        return lines

    def names(self):
        return [st.name for st in self.stages]

    def before_step_size(self):
        """The stages that run before the step size is chosen (neighbours, state, timestep)."""
        return [st for st in self.stages if st.phase in BEFORE_STEP_SIZE]

    def after_step_size(self):
        return [st for st in self.stages if st.phase not in BEFORE_STEP_SIZE]

    def find(self, kind):
        """The stages that are instances of kind (a class or a tuple of classes)."""
        return [st for st in self.stages if isinstance(st, kind)]

    def first(self, kind):
        """The first stage that is an instance of kind, or None."""
        return next((st for st in self.stages if isinstance(st, kind)), None)


def build_plan(stage_list):
    """Order stage_list by phase (stable) and check its fields; a Plan, or PlanError."""
    for st in stage_list:
        if st.phase not in PHASES:
            raise PlanError(f"{st.name}: unknown phase '{st.phase}'")
        for field in (*st.reads, *st.writes):
            if field_kind(field) is None:
                raise PlanError(f"{st.name}: unknown field '{field}' (core.fields.FIELDS)")
        for field in st.writes:
            if "@" in field:
                raise PlanError(f"{st.name}: writes '{field}'; only reads may name @previous")
    ordered = sorted(stage_list, key=lambda st: PHASES.index(st.phase))
    written = set()
    for st in ordered:
        for field in st.reads:
            if field_kind(field) == PER_STEP and field not in written:
                raise PlanError(f"{st.name} reads '{field}' before any stage writes it this step")
        written.update(st.writes)
    return Plan(ordered)
