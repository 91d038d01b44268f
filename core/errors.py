"""The project's error types, all in one place; the CLI maps each family to its exit code.

InputError and its kinds: what the user gave cannot be run (exit 2, one line naming the key
or the file, nothing written). RunUnstable: the run left what the model can answer (exit 3,
the last good output kept). PlanError: the stages cannot run in any order, a fault of the
code that wired them, not of the scene.
"""


class InputError(ValueError):
    """Bad input, reported in one line (exit code 2); `section` is the scene section a
    solver's message is about, when the message does not name its key itself."""
    section = ""


class SceneError(InputError):
    """A scene is invalid; the message names the key and the problem."""


class MeshError(InputError):
    """A mesh (generated, read, or handed in) is unusable; the message names why.

    Raised for: a missing named physical group, inverted or degenerate elements, facets of a
    group that are not on the mesh boundary, unsupported element types, an unreadable file,
    and invalid generator parameters.
    """
    section = "far_field"


class MaterialError(InputError):
    """Elastic constants are invalid (non-positive modulus or density, nu outside (-1, 1/2))."""
    section = "far_field"


class FarFieldError(InputError):
    """A far-field option or call does not fit the mesh (unknown group, bad roller plane,
    unusable time step, receiver outside the mesh ...)."""
    section = "far_field"


class PlanError(ValueError):
    """The stages cannot run in any phase order: a field is unknown, or read before it is
    written."""


class RunUnstable(RuntimeError):
    """The run became numerically unstable; the message names step, time, where and what."""
