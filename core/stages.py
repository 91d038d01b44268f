"""The stage machinery: a stage does one physical thing once per step; the plan orders them.

A stage is called as stage(ctx) with the run's StepContext. It names its phase and the
fields (core/fields.py) it reads and writes, so that the plan (coupling/plan.py) can order
the stages and check that every field is written before it is read. SPH stages live in
sph/stages.py, far-field stages in coupling/far_field.py, the band's in coupling/band.py.

Phases, in the order a step runs them:
    neighbours -> state -> timestep -> rates -> to_fe -> fe_step -> to_sph -> integrate
The first three run before the step size is known (the loop takes the smallest limit the
timestep stages report); see sph/integrate.py for the time-centring of each phase.
"""
from dataclasses import dataclass, field

import numpy as np

PHASES = ("neighbours", "state", "timestep", "rates", "to_fe", "fe_step", "to_sph", "integrate")
#: the phases that run before the step size is chosen
BEFORE_STEP_SIZE = ("neighbours", "state", "timestep")


class OneRank:
    """The reductions over MPI ranks that stages and the loop ask for, for one process: each
    returns its argument. Distributed particles (sph/halo.py's Ranks) reduce over ranks."""
    size = 1
    rank = 0

    def sum(self, value):
        return value

    def max(self, value):
        return value

    def min(self, value):
        return value


@dataclass
class StepContext:
    """What the stages of one run share: the particles, the step sizes and the budgets.

    dt_prev [s] the last step (0 before the first), dt [s] this step, dt_kick [s] the
    leap-frog kick interval; impulse_external (3,) [N s] and work_external [J] of walls and
    supports (not gravity, which is a potential: see potential_energy), over all ranks;
    ranks: the reductions over the ranks that share the particles (OneRank: none).
    """
    particles: object
    time: float = 0.0
    step: int = 0
    dt_prev: float = 0.0
    dt: float = 0.0
    dt_kick: float = 0.0
    dt_limits: dict = field(default_factory=dict)
    rebuild_neighbours: bool = True
    impulse_external: np.ndarray = field(default_factory=lambda: np.zeros(3))
    work_external: float = 0.0
    gravity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    stats: dict = field(default_factory=dict)
    ranks: object = field(default_factory=OneRank)

    #: the ranks' communicator is this process's, not state (coupling/checkpoint.py)
    checkpoint_skip = ("ranks",)

    @property
    def kick_time(self):
        """The time the leap-frog velocities have reached, t - dt_prev / 2 (0 before the
        first step) [s]: the external impulse of a constant force is F times it."""
        return self.time - 0.5 * self.dt_prev if self.step else 0.0


class Stage:
    """One physical thing done once per step; subclasses set phase, reads and writes.

    own_rows_only: the stage reads the fields of its own particles only, never of their
    neighbours (with the particles spread over ranks, no halo update need precede it)."""
    phase = ""
    reads = ()
    writes = ()
    own_rows_only = False

    @property
    def name(self):
        return type(self).__name__

    def describe(self):
        """One line for `crater check`."""
        return self.name
