"""Checkpoints of a running Simulation, and the restart from one (`crater run --resume`).

A checkpoint holds the whole state the next step reads, so that a run resumed from it takes
the same steps, bitwise, as the run that was never stopped:
- the StepContext (time, step, the last step size dt_prev that the leap-frog's kick
  interval needs, the external impulse and work) and the particles (every array, ghosts
  and neighbour lists with the Verlet skin's reference positions in Particles.extra);
- every stage of the plan, every watcher and recorder, the energy budget: their numbers
  (arrays, floats, ints, flags, strings), found by walking the objects' attributes
  (`state_of`), objects of this project only, each object once;
- the far field's own state outside Python objects (`FarField.checkpoint_arrays`: u, v and
  the stiffness product K u in flight);
- the Simulation's own: the first step size, the receivers' peak velocities, the next
  output time, the stage wall times, the history rows and the writer's field-file index.

A checkpoint is one `.npz` file per rank (`checkpoints/step_NNNNNNNNN.rankR.npz`), written
to a temporary name, flushed and renamed (a reader never sees half a file), with a SHA-256
of its content inside it: a truncated or damaged file fails the check and the one before
it is used. The last two are kept. Configuration (materials, options, meshes, compiled
kernels) is not in it: a resumed run builds its scene again, and the checkpoint is refused
if the scene (its resolved SI values) or the number of ranks differs.
"""
import glob
import hashlib
import io
import json
import os
import re

import numpy as np

from core.errors import InputError

#: the packages whose objects' attributes are state (anything else, dolfinx's and PETSc's
#: objects, compiled functions, is configuration or is saved by checkpoint_arrays)
PROJECT_PACKAGES = ("coupling", "sph", "fem", "core")
#: what a checkpoint's format is, refused when it differs
FORMAT = 1
KEEP = 2
FOLDER = "checkpoints"
_NAME = re.compile(r"step_(\d{9})\.rank(\d+)\.npz$")


class CheckpointError(InputError):
    """A resume that cannot be done: no good checkpoint, another scene, other ranks."""


def _is_state_object(obj):
    module = type(obj).__module__.split(".")[0]
    if module not in PROJECT_PACKAGES or not hasattr(obj, "__dict__"):
        return False
    # frozen dataclasses are configuration (materials, options, scene records)
    params = getattr(type(obj), "__dataclass_params__", None)
    return not (params is not None and params.frozen)


def _scalar(v):
    return isinstance(v, (bool, int, float, str, type(None), np.bool_, np.integer, np.floating))


def _plain(v):
    """A scalar (or list/tuple of scalars) as JSON, its type kept: (tag, value)."""
    if isinstance(v, (bool, np.bool_)):
        return ["bool", bool(v)]
    if isinstance(v, (int, np.integer)):
        return ["int", int(v)]
    if isinstance(v, (float, np.floating)):
        return ["float", float(v).hex()]
    if isinstance(v, str):
        return ["str", v]
    if v is None:
        return ["none", None]
    return ["tuple" if isinstance(v, tuple) else "list", [_plain(x) for x in v]]


def _unplain(tagged):
    tag, v = tagged
    if tag == "float":
        return float.fromhex(v)
    if tag in ("list", "tuple"):
        items = [_unplain(x) for x in v]
        return tuple(items) if tag == "tuple" else items
    return v


def _sequence_of_scalars(v):
    return isinstance(v, (list, tuple)) and all(_scalar(x) for x in v)


def state_of(roots):
    """(arrays {path: ndarray}, scalars {path: tagged}) of the state reachable from roots
    ({name: object}): every array, scalar and list of scalars among the attributes of this
    project's objects, in their lists and in their dicts of such values, each object and
    array once. A class may name attributes that are not state (`checkpoint_skip`: caches
    rebuilt on use) and give arrays held outside Python objects (`checkpoint_arrays()`:
    {name: a writable array view}, the far field's dolfinx vectors)."""
    arrays, scalars, seen = {}, {}, set()

    def value(path, v):
        if isinstance(v, np.ndarray):
            if id(v) not in seen:
                seen.add(id(v))
                arrays[path] = v
        elif _scalar(v) or _sequence_of_scalars(v):
            scalars[path] = _plain(v)
        elif isinstance(v, dict) and all(isinstance(k, str) for k in v):
            scalars[path + "{}"] = ["dict", sorted(v)]
            for k, x in v.items():
                value(f"{path}{{{k}}}", x)
        elif isinstance(v, (list, tuple)):
            for i, x in enumerate(v):
                value(f"{path}[{i}]", x)
        elif _is_state_object(v):
            walk(path, v)

    def walk(path, obj):
        if id(obj) in seen:
            return
        seen.add(id(obj))
        skip = getattr(type(obj), "checkpoint_skip", ())
        for k, v in vars(obj).items():
            if k not in skip:
                value(f"{path}.{k}", v)
        if hasattr(obj, "checkpoint_arrays"):
            for k, v in obj.checkpoint_arrays().items():
                arrays[f"{path}#{k}"] = v

    for name, obj in roots.items():
        value(name, obj)
    return arrays, scalars


def _depth(path):
    d = path.count(".") + path.count("{") + path.count("[") + path.count("#")
    return (d - 0.5 if path.endswith("{}") else d, path)


def restore_state(roots, arrays, scalars):
    """Put a state_of() result back into the objects reachable from roots (a Simulation
    built from the same scene): arrays in place where their shape and type agree (so that
    whatever shares them sees the new values), else replaced; scalars set; dicts given the
    keys they had. Raises CheckpointError for a path that leads nowhere."""
    for path in sorted(set(arrays) | set(scalars), key=_depth):
        parent, key, kind = _parent(roots, path)
        if path.endswith("{}"):
            d = _get(parent, key, kind)
            if not isinstance(d, dict):
                d = {}
                _set(parent, key, kind, d)
            for k in [k for k in d if k not in scalars[path][1]]:
                del d[k]
            continue
        if kind == "#":
            view = parent.checkpoint_arrays()[key]
            view[...] = arrays[path]
            continue
        new = arrays[path] if path in arrays else _unplain(scalars[path])
        old = _get(parent, key, kind)
        if isinstance(new, np.ndarray) and isinstance(old, np.ndarray) \
                and old.shape == new.shape and old.dtype == new.dtype and old.flags.writeable:
            old[...] = new
        else:
            _set(parent, key, kind, new)


def _get(parent, key, kind):
    if kind == ".":
        return getattr(parent, key, None)
    if kind == "{":
        return parent.get(key)
    return parent[key] if key < len(parent) else None


def _set(parent, key, kind, value):
    if kind == ".":
        setattr(parent, key, value)
    else:
        parent[key] = value


_STEP = re.compile(r"\.([A-Za-z_]\w*)|\{([^}]*)\}|\[(\d+)\]|#(\w+)")


def _parent(roots, path):
    """(what holds path's last part, that part, its kind: '.' attribute, '{' dict key,
    '[' list index, '#' checkpoint_arrays name)."""
    head = re.match(r"[A-Za-z_]\w*", path).group(0)
    steps = []
    for m in _STEP.finditer(path, len(head)):
        attr, item, index, view = m.groups()
        steps.append((".", attr) if attr is not None else ("{", item) if item is not None
                     else ("[", int(index)) if index is not None else ("#", view))
    if path.endswith("{}"):
        steps = steps[:-1] if steps and steps[-1] == ("{", "") else steps
    node = roots[head]
    for kind, key in steps[:-1]:
        node = _get(node, key, kind) if kind != "#" else None
        if node is None:
            raise CheckpointError(f"the checkpoint holds {path}, which this build has not "
                                  "(another version of the code?)")
    kind, key = steps[-1]
    return node, key, kind


# ---------------------------------------------------------------------- files
def _digest(arrays, meta_bytes):
    h = hashlib.sha256(meta_bytes)
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(k.encode())
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def checkpoint_path(outdir, step, rank):
    return os.path.join(outdir, FOLDER, f"step_{step:09d}.rank{rank}.npz")


def write_checkpoint(path, arrays, meta):
    """One checkpoint file: arrays and meta (JSON-able) with their SHA-256, written to a
    temporary file, flushed to disk, then renamed over path."""
    meta_bytes = json.dumps(meta, sort_keys=True).encode()
    payload = {f"a:{k}": v for k, v in arrays.items()}
    payload["meta"] = np.frombuffer(meta_bytes, dtype=np.uint8)
    payload["sha256"] = np.frombuffer(_digest(arrays, meta_bytes).encode(), dtype=np.uint8)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        np.savez(f, **payload)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def read_checkpoint(path):
    """(arrays, meta) of a checkpoint file, or raises CheckpointError when it cannot be
    read or its SHA-256 does not match (truncated, damaged)."""
    try:
        with open(path, "rb") as f:
            data = np.load(io.BytesIO(f.read()), allow_pickle=False)
            arrays = {k[2:]: data[k] for k in data.files if k.startswith("a:")}
            meta_bytes = data["meta"].tobytes()
            digest = data["sha256"].tobytes().decode()
    except Exception as err:   # noqa: BLE001 - any damage is the same answer: not usable
        raise CheckpointError(f"{path}: unreadable ({type(err).__name__}: {err})") from None
    if _digest(arrays, meta_bytes) != digest:
        raise CheckpointError(f"{path}: checksum does not match (truncated or damaged)")
    return arrays, json.loads(meta_bytes)


def checkpoint_steps(outdir, rank):
    """The steps of this rank's checkpoint files in OUTDIR, newest first."""
    steps = []
    for path in glob.glob(os.path.join(outdir, FOLDER, f"step_*.rank{rank}.npz")):
        m = _NAME.search(path)
        if m:
            steps.append(int(m.group(1)))
    return sorted(steps, reverse=True)


def prune_checkpoints(outdir, rank, keep=KEEP):
    """Remove this rank's checkpoints but the newest `keep`."""
    for step in checkpoint_steps(outdir, rank)[keep:]:
        try:
            os.remove(checkpoint_path(outdir, step, rank))
        except FileNotFoundError:
            pass


def scene_digest(scene):
    """SHA-256 of a scene's resolved values (SI), to refuse resuming another scene."""
    text = json.dumps(scene.to_dict(), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


# ---------------------------------------------------------------------- a run's checkpoints
def _rows_to_json(rows):
    return [[[k, _plain(v)] for k, v in row.items()] for row in rows]


def _rows_from_json(rows):
    return [{k: _unplain(v) for k, v in row} for row in rows]


class Checkpoints:
    """When and where a run writes its checkpoints: every `every_steps` steps and every
    `every_minutes` of wall time (either may be None), and at a stop (SIGTERM/SIGINT).
    identity: what a resume must match (scene digest, ranks, the run's arguments)."""

    def __init__(self, outdir, every_steps, every_minutes, comm, identity, wall_before=0.0):
        import time
        self.outdir = outdir
        self.every_steps = every_steps
        self.every_seconds = None if every_minutes is None else 60.0 * every_minutes
        self.comm = comm
        self.identity = identity
        self.clock = time.perf_counter
        self.last = self.clock()
        self.t_start = self.last
        self.wall_before = wall_before    # the wall seconds of the runs before a resume
        self.written = []                 # (step, seconds to write) of this process

    def due(self, step):
        due = bool(self.every_steps) and step % self.every_steps == 0
        if self.every_seconds is not None:
            late = self.clock() - self.last >= self.every_seconds
            if self.comm.size > 1:   # rank 0's clock decides for all
                late = self.comm.bcast(late, root=0)
            due = due or late
        return due

    def after_step(self, sim, writer, force=False):
        if force or self.due(sim.ctx.step):
            self.save(sim, writer)

    def save(self, sim, writer):
        """Write this rank's checkpoint of sim's state now, then keep the newest KEEP."""
        t0 = self.clock()
        arrays, scalars = state_of({"sim": sim})
        ctx = sim.ctx
        meta = {
            "format": FORMAT, "step": ctx.step, "time": float(ctx.time).hex(),
            "rank": self.comm.rank, "identity": self.identity, "scalars": scalars,
            "history": _rows_to_json(sim.history),
            "pvd": [[float(t).hex(), f] for t, f in (writer.pvd if writer is not None else [])],
            "wall_time_s": self.wall_before + (t0 - self.t_start),
        }
        write_checkpoint(checkpoint_path(self.outdir, ctx.step, self.comm.rank), arrays, meta)
        self.comm.Barrier()   # the set of a step is whole before an older one goes
        prune_checkpoints(self.outdir, self.comm.rank)
        self.last = self.clock()
        self.written.append((ctx.step, self.last - t0,
                             os.path.getsize(checkpoint_path(self.outdir, ctx.step, self.comm.rank))))

    def summary(self):
        """For summary.json: how many checkpoints this process wrote, their wall time [s]
        and the size of the last one (this rank's file) [MiB]."""
        return {"written": len(self.written), "seconds": sum(w[1] for w in self.written),
                "last_mib": self.written[-1][2] / 2 ** 20 if self.written else 0.0,
                "every_steps": self.every_steps,
                "every_minutes": None if self.every_seconds is None else self.every_seconds / 60}


def newest_checkpoint(outdir, comm):
    """(step, arrays, meta) of the newest checkpoint that every rank has, can read and
    whose checksum holds; a damaged one, or one that a rank lacks (a run killed while the
    ranks wrote a step's set), is passed over for the one before it (its path and why in
    the returned meta's "passed_over"). Raises CheckpointError when there is none.
    Collective."""
    mine = checkpoint_steps(outdir, comm.rank)
    if comm.size > 1:
        everyone = comm.allgather(mine)
        common = set(everyone[0]).intersection(*everyone[1:])
        passed = [f"step {step}: not every rank has its checkpoint"
                  for step in sorted(set().union(*everyone) - common, reverse=True)]
    else:
        common, passed = set(mine), []
    for step in sorted(common, reverse=True):
        try:
            good = (step,) + read_checkpoint(checkpoint_path(outdir, step, comm.rank))
            why = ""
        except CheckpointError as err:
            good, why = None, str(err)
        whys = comm.allgather(why) if comm.size > 1 else [why]
        if not any(whys):
            step, arrays, meta = good
            meta["passed_over"] = passed
            return step, arrays, meta
        passed.extend(w for w in whys if w)
    why = "; ".join(passed) or f"no checkpoint in {os.path.join(outdir, FOLDER)}"
    raise CheckpointError(f"nothing to resume from: {why}")


def restore_simulation(sim, arrays, meta, identity):
    """Put a checkpoint into sim (built from the same scene, on as many ranks); raises
    CheckpointError when its identity (scene, ranks, format) is not this run's."""
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint format {meta.get('format')}, this code reads {FORMAT}")
    theirs = meta["identity"]
    for key, what in (("scene", "another scene (its resolved values differ from the "
                                "scene file's now)"),
                      ("ranks", f"{theirs.get('ranks')} rank(s), not {identity.get('ranks')}"),
                      ("max_steps", f"--max-steps {theirs.get('max_steps')}")):
        if theirs.get(key) != identity.get(key):
            raise CheckpointError(f"the checkpoint was written by a run of {what}: resume "
                                  "the run as it was started")
    restore_state({"sim": sim}, arrays, meta["scalars"])
    sim.history = _rows_from_json(meta["history"])
    return {"rows": sim.history,
            "pvd": [(float.fromhex(t), f) for t, f in meta["pvd"]],
            "wall_time_s": meta["wall_time_s"]}


def remove_checkpoints(outdir):
    """Remove every rank's checkpoint files (a run that is done): run.json stays."""
    for path in glob.glob(os.path.join(outdir, FOLDER, "step_*.npz*")):
        os.remove(path)
