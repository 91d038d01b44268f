"""The registry of the fields that stages read and write (Stage.reads, Stage.writes).

A state field is carried from step to step and exists from the start (the particles'
arrays, the pounder's and the far field's state). A per-step field is a product of the
step (neighbour lists, gradients, the step size, the new rates): a stage may read it only
after an earlier stage of the same step wrote it. A read written "name@previous" is the
value the last step left (it needs no writer this step). The plan (coupling/plan.py)
refuses a stage naming a field that is not here.
"""
STATE = "state"
PER_STEP = "per_step"

FIELDS = {
    # carried from step to step
    "x": (STATE, "particle positions [m]"),
    "v": (STATE, "particle velocities, at t - dt/2 [m/s]"),
    "m": (STATE, "particle masses [kg]"),
    "rho": (STATE, "densities [kg/m^3]"),
    "h": (STATE, "smoothing lengths [m]"),
    "p": (STATE, "pressures, compression-positive [Pa]"),
    "s": (STATE, "deviatoric stresses (n, 3, 3) [Pa]"),
    "c": (STATE, "sound speeds [m/s]"),
    "e": (STATE, "specific internal energies [J/kg]"),
    "pounder": (STATE, "the rigid pounder's height and velocity"),
    # products of one step
    "rebuild": (PER_STEP, "whether the neighbour list is rebuilt this step"),
    "neighbours": (PER_STEP, "the neighbour lists (CSR)"),
    "ghosts": (PER_STEP, "the mirror ghosts' sources and maps"),
    "halo": (PER_STEP, "the other ranks' particles within reach, and their fields (MPI)"),
    "ghost_fields": (PER_STEP, "the ghosts' copies of their sources' fields"),
    "velocity_gradient": (PER_STEP, "L = grad v, eq. (9) [1/s]"),
    "shape_matrix": (PER_STEP, "the kernel-gradient correction's B (n, 3, 3)"),
    "drho_dt": (PER_STEP, "continuity rate, eq. (9) [kg/m^3/s]"),
    "dt": (PER_STEP, "this step's size [s]"),
    "v_pred": (PER_STEP, "velocities predicted at t [m/s]"),
    "dv_dt": (PER_STEP, "accelerations, eq. (18) and body forces [m/s^2]"),
    "dv_dt_external": (PER_STEP, "the part of dv_dt from walls and supports [m/s^2]"),
    "dv_dt_mirror": (PER_STEP, "the reaction of mirror walls on each particle [m/s^2]"),
    "mirror_power": (PER_STEP, "the power of mirror walls per unit mass [W/kg]"),
    "de_dt": (PER_STEP, "specific internal energy rate, eq. (11) [W/kg]"),
    "fe_forces": (PER_STEP, "external forces on the far-field nodes [N]"),
    "fe_state": (PER_STEP, "the far field's displacement and velocity after its step"),
}


def field_kind(name):
    """STATE or PER_STEP for a read or write (a "@previous" suffix names the last step's
    value of a field: a state); None for a name not in the registry."""
    base, _, when = name.partition("@")
    if base not in FIELDS or when not in ("", "previous"):
        return None
    return STATE if when else FIELDS[base][0]
