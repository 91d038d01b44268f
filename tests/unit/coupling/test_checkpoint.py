"""coupling/checkpoint.py: the state walk and its restore, the checkpoint files (atomic,
checksummed, the last two kept) and what a resume refuses. Reference for the round trip: the
same Simulation run on without a stop (bitwise: a restart must not move the answer)."""
import numpy as np
import pytest
from mpi4py import MPI

from core.errors import RunUnstable
from coupling import checkpoint as ck
from tests.helpers import elastic_box, simulation

BOX = elastic_box((0.0, 0.0), (0.2, 0.1), 0.01,
                  boundaries=[{"kind": "no_slip", "point": [0.0, 0.0], "normal": [0.0, 1.0]}])


def box():
    raw = dict(BOX, run={"end_time": 1.0, "gravity": [0.0, -9.81], "output_every": 1e-5})
    return simulation(raw)


def identity(sim):
    return {"scene": ck.scene_digest(sim.scene), "ranks": 1, "max_steps": None}


def run_to(sim, steps):
    sim.run(None, max_steps=steps)
    return sim.history


def saved(sim):
    """A checkpoint of sim now, as written and read back through a file."""
    arrays, scalars = ck.state_of({"sim": sim})
    return {k: np.array(v) for k, v in arrays.items()}, scalars


def test_restored_run_takes_the_same_steps_bitwise():
    a = box()
    run_to(a, 40)
    arrays, scalars = saved(a)
    history = list(a.history)
    meta = {"format": ck.FORMAT, "identity": identity(a), "scalars": scalars,
            "history": ck._rows_to_json(history), "pvd": [], "wall_time_s": 1.0}
    rows_a = run_to(a, 80)
    b = box()
    ck.restore_simulation(b, arrays, meta, identity(b))
    assert b.ctx.step == 40 and b.history == history
    rows_b = run_to(b, 80)
    assert len(rows_a) == len(rows_b) > 40
    assert rows_a == rows_b   # every number of every row, bitwise


def test_a_state_left_out_changes_the_answer():
    """The round trip above can fail: without the particles' internal energy the resumed
    run's budget breaks, and the energy guard stops it (coupling/guards.py)."""
    a = box()
    run_to(a, 40)
    arrays, scalars = saved(a)
    rows_a = run_to(a, 80)
    b = box()
    del arrays[next(k for k in arrays if k.endswith("particles.e"))]
    ck.restore_state({"sim": b}, arrays, scalars)
    b.history = list(rows_a[:len(rows_a) - 40])
    with pytest.raises(RunUnstable, match="energy"):
        run_to(b, 80)


def test_scalars_keep_their_type_and_every_bit():
    for v in (0.1, -0.0, 1e-310, float("inf"), 7, True, None, "x", (1.5, 2), [3, 4.25]):
        back = ck._unplain(ck._plain(v))
        assert back == v and type(back) is type(v)
    nan = ck._unplain(ck._plain(float("nan")))
    assert nan != nan


def test_a_path_the_build_has_not_is_refused():
    b = box()
    with pytest.raises(ck.CheckpointError, match="another version of the code"):
        ck.restore_state({"sim": b}, {"sim.no_such.thing": np.zeros(2)}, {})


def test_files_are_checked_and_only_the_last_two_kept(tmp_path):
    arrays = {"x": np.arange(1000.0), "i": np.arange(5)}
    for step in (10, 20, 30):
        ck.write_checkpoint(ck.checkpoint_path(tmp_path, step, 0), arrays, {"step": step})
        ck.prune_checkpoints(tmp_path, 0)
    assert ck.checkpoint_steps(tmp_path, 0) == [30, 20]
    back, meta = ck.read_checkpoint(ck.checkpoint_path(tmp_path, 30, 0))
    assert meta == {"step": 30} and np.array_equal(back["x"], arrays["x"])
    assert not list((tmp_path / ck.FOLDER).glob("*.tmp"))
    # a changed byte inside the data: the zip's CRC or the SHA-256 finds it
    path = ck.checkpoint_path(tmp_path, 30, 0)
    data = bytearray(open(path, "rb").read())
    data[len(data) // 3] ^= 0xFF
    open(path, "wb").write(bytes(data))
    with pytest.raises(ck.CheckpointError):
        ck.read_checkpoint(path)
    step, _, meta = ck.newest_checkpoint(tmp_path, MPI.COMM_WORLD)
    assert step == 20 and len(meta["passed_over"]) == 1
    ck.remove_checkpoints(tmp_path)
    with pytest.raises(ck.CheckpointError, match="nothing to resume from"):
        ck.newest_checkpoint(tmp_path, MPI.COMM_WORLD)


def test_the_checksum_covers_the_content(tmp_path):
    """A file whose arrays were changed and whose zip is whole (written again with the old
    checksum) fails the SHA-256."""
    path = ck.checkpoint_path(tmp_path, 1, 0)
    ck.write_checkpoint(path, {"x": np.ones(4)}, {"step": 1})
    with np.load(path) as f:
        payload = {k: f[k] for k in f.files}
    payload["a:x"] = np.full(4, 2.0)
    with open(path, "wb") as f:
        np.savez(f, **payload)
    with pytest.raises(ck.CheckpointError, match="checksum"):
        ck.read_checkpoint(path)


def test_another_scene_or_ranks_is_refused():
    a = box()
    arrays, scalars = saved(a)
    theirs = dict(identity(a), scene="0" * 64)
    meta = {"format": ck.FORMAT, "identity": theirs, "scalars": scalars, "history": [],
            "pvd": [], "wall_time_s": 0.0}
    with pytest.raises(ck.CheckpointError, match="another scene"):
        ck.restore_simulation(box(), arrays, meta, identity(a))
    meta["identity"] = dict(identity(a), ranks=2)
    with pytest.raises(ck.CheckpointError, match="2 rank"):
        ck.restore_simulation(box(), arrays, meta, identity(a))
    meta["format"] = ck.FORMAT + 1
    with pytest.raises(ck.CheckpointError, match="format"):
        ck.restore_simulation(box(), arrays, meta, identity(a))


C250 = ["sph.spacing=250", "far_field.element_size=250", "bodies.0.radius=4250",
        "bodies.0.length=4500", "bodies.0.center=[0,0,-4500]", "bodies.0.min=[0,0,-4500]"]
SHIPPED = {
    "lamb": [],
    "pounder_sph": ["sph.spacing=200"],
    "column_collapse": [],
    "oscillating_plate": [],
    "elastic_rings": [],
    "soil_column": [],
    "dr_crater": C250 + ["damping.ratio=0.05", "damping.frequencies=[2,40]"],
}


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_every_shipped_scene_resumes_bitwise(name, scene_path):
    """Each shipped scene's stages (walls, ghosts, supports, the far field alone and coupled,
    the pounder, Rayleigh damping) restored from a checkpoint at step 20 take steps 21-40
    as the run that went on: every history row (one per step) equal bitwise."""
    from coupling.cli import build
    overrides = SHIPPED[name] + ["run.output_every=1e-12"]
    a = build(scene_path(name), overrides)
    run_to(a, 20)
    arrays, scalars = saved(a)
    meta = {"format": ck.FORMAT, "identity": identity(a), "scalars": scalars,
            "history": ck._rows_to_json(a.history), "pvd": [], "wall_time_s": 0.0}
    rows_a = run_to(a, 40)
    b = build(scene_path(name), overrides)
    ck.restore_simulation(b, arrays, meta, identity(b))
    rows_b = run_to(b, 40)
    assert len(rows_a) == 41 and rows_a == rows_b


def test_checkpoints_every_steps_every_minutes_and_at_a_stop(tmp_path):
    sim = box()
    by_steps = ck.Checkpoints(tmp_path / "steps", 4, None, MPI.COMM_WORLD, identity(sim))
    sim.run(None, max_steps=10, checkpoints=by_steps)
    assert [w[0] for w in by_steps.written] == [4, 8]
    assert ck.checkpoint_steps(tmp_path / "steps", 0) == [8, 4]
    sim = box()
    by_clock = ck.Checkpoints(tmp_path / "clock", None, 1e-12, MPI.COMM_WORLD, identity(sim))
    sim.run(None, max_steps=3, checkpoints=by_clock)
    assert [w[0] for w in by_clock.written] == [1, 2, 3]
    sim = box()
    never = ck.Checkpoints(tmp_path / "stop", None, None, MPI.COMM_WORLD, identity(sim))
    sim.run(None, max_steps=10, stop=lambda: sim.ctx.step == 6, checkpoints=never)
    assert [w[0] for w in never.written] == [6] and sim.interrupted
    summary = never.summary()
    assert summary["written"] == 1 and summary["last_mib"] > 0


class _TwoRanks:
    """Rank 0's view of a two-rank job whose rank 1 has only the checkpoint of step 10 (a
    run killed while the ranks wrote step 20's set) and reads it fine."""
    rank, size = 0, 2

    def allgather(self, mine):
        return [mine, [10] if isinstance(mine, list) else ""]


def test_a_step_that_not_every_rank_has_is_passed_over(tmp_path):
    arrays = {"x": np.arange(10.0)}
    for step in (10, 20):
        ck.write_checkpoint(ck.checkpoint_path(tmp_path, step, 0), arrays, {"step": step})
    step, _, meta = ck.newest_checkpoint(tmp_path, _TwoRanks())
    assert step == 10
    assert meta["passed_over"] == ["step 20: not every rank has its checkpoint"]
