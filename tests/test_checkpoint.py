"""Checkpoints: complete state, exact continuation, safe files, crash-safe writes, runaway detection."""

import copy
import json

import numpy as np
import pytest

import grainlab as gl
from conftest import compacted
from grainlab.experiments import checkpoint
from grainlab.engine import measure
from grainlab.io import results
from grainlab.engine.simulation import SimulationError
from grainlab.lab.triaxial import Triaxial


@pytest.fixture(scope="module")
def base():
    return compacted(250, 5, 0.2, 100e3)


def _tx(base, path):
    return Triaxial(copy.deepcopy(base), path, 100e3, inertial_number=1e-3, record_every=5e-4)


def _parts(tx):
    sim = tx.sim
    out = {"sim": sim, "particles": sim.particles, "walls": sim.walls, "contacts": sim.contacts, "law": sim.law,
           "triaxial": tx}
    if tx.servo is not None:
        out["servo"] = tx.servo
    return out


def _assert_same_state(a, b):
    """Every attribute of every part equal: value, type and (arrays) dtype and shape."""
    links = checkpoint._LINKS
    for name, pa in _parts(a).items():
        pb = _parts(b)[name]
        skip = links.get(type(pa).__name__, ())
        va = {k: v for k, v in vars(pa).items() if k not in skip}
        vb = {k: v for k, v in vars(pb).items() if k not in skip}
        assert va.keys() == vb.keys(), name
        for k, x in va.items():
            y = vb[k]
            if isinstance(x, np.ndarray):
                assert x.dtype == y.dtype and x.shape == y.shape, (name, k)
                np.testing.assert_array_equal(x, y, err_msg=f"{name}.{k}")
            else:
                assert x == y and type(x) is type(y) or (isinstance(x, float) and np.isnan(x) and np.isnan(y)), \
                    (name, k, x, y)
    assert np.array_equal(np.array(a.history.rows), np.array(b.history.rows), equal_nan=True)


@pytest.mark.parametrize("path,strain", [("drained-compression", 0.004), ("undrained-extension", -0.004)])
def test_a_run_restored_mid_test_continues_bit_for_bit(base, path, strain, tmp_path):
    """Checkpoint at step k inside the loading loop, read the file back, continue both: the rows of the
    original and the restored run are equal to the last bit, and so is the whole state at the end."""
    a = _tx(base, path)
    k = a.sim.step_count + 700

    def save_at_k(tx):
        if tx.sim.step_count == k:
            checkpoint.write(tmp_path, tx, {"peak": 1.5, "note": "x"})

    a.run(strain, on_check=save_at_k)
    b, driver = checkpoint.read(tmp_path / checkpoint.NAME)
    assert driver == {"peak": 1.5, "note": "x"}
    assert b.sim.step_count == k and 1 < len(b.history) < len(a.history)
    b.run(strain)
    _assert_same_state(a, b)


def test_restore_reproduces_every_attribute(base, tmp_path):
    tx = _tx(base, "drained-compression")
    tx.run(0.001)
    checkpoint.write(tmp_path, tx, {})
    _assert_same_state(tx, checkpoint.read(tmp_path / checkpoint.NAME)[0])


def test_an_attribute_without_a_stored_form_is_refused(base, tmp_path):
    tx = _tx(base, "drained-compression")
    tx.sim.extra = object()  # a future attribute nobody taught the checkpoint about
    with pytest.raises(TypeError, match=r"Simulation.extra of type object has no stored form"):
        checkpoint.write(tmp_path, tx, {})


def test_a_crash_while_writing_keeps_the_last_checkpoint(base, tmp_path, monkeypatch):
    tx = _tx(base, "drained-compression")
    checkpoint.write(tmp_path, tx, {"n": 1})
    tx.run(0.001)

    def crash(path, data):  # the process dies half-way through the new file
        with open(path, "wb") as f:
            f.write(data[: len(data) // 2])
        raise OSError("disk full")

    monkeypatch.setattr(results, "write_atomic", crash)
    with pytest.raises(OSError):
        checkpoint.write(tmp_path, tx, {"n": 2})
    monkeypatch.undo()
    restored, driver, path = checkpoint.read_latest(tmp_path)
    assert driver == {"n": 1} and path.name == checkpoint.NAME and len(restored.history) == 0

    # killed between the two renames: only the previous checkpoint carries a name
    checkpoint.write(tmp_path, tx, {"n": 2})
    (tmp_path / checkpoint.NAME).unlink()
    restored, driver, path = checkpoint.read_latest(tmp_path)
    assert driver == {"n": 1} and path.name == checkpoint.PREVIOUS


def test_damaged_foreign_and_pickled_checkpoints_are_refused_clearly(base, tmp_path):
    tx = _tx(base, "drained-compression")
    checkpoint.write(tmp_path, tx, {"n": 1})
    checkpoint.write(tmp_path, tx, {"n": 2})
    last, prev = tmp_path / checkpoint.NAME, tmp_path / checkpoint.PREVIOUS
    blob = last.read_bytes()
    last.write_bytes(blob[: len(blob) // 3])  # truncated: fall back to the previous one
    assert checkpoint.read_latest(tmp_path)[1] == {"n": 1}
    with pytest.raises(ValueError, match=r"checkpoint '.*checkpoint.npz': not a readable grainlab checkpoint"):
        checkpoint.read(last)

    results.save_sample(last, {"pos": np.zeros((1, 3)), "radius": np.ones(1), "density": np.ones(1),
                               "wall_point": np.zeros((6, 3)), "wall_normal": np.zeros((6, 3))}, {})
    with pytest.raises(ValueError, match=r"not a grainlab checkpoint \(format tag 'grainlab-sample'\)"):
        checkpoint.read(last)

    header = {"format": checkpoint.FORMAT, "version": checkpoint.VERSION, "arrays": ["payload"], "checksum": "",
              "meta": {}}
    np.savez(last, header=np.array(json.dumps(header)), payload=np.array([object()], dtype=object))
    with pytest.raises(ValueError, match=r"not a readable grainlab checkpoint \(ValueError: Object arrays cannot be "
                                         r"loaded when allow_pickle=False"):
        checkpoint.read(last)  # refused before anything is unpickled
    with np.load(prev, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    altered = dict(data, **{"particles.pos": data["particles.pos"] + 1e-9})  # an array altered after writing
    np.savez(prev, **altered)
    with pytest.raises(ValueError, match=r"checksum mismatch"):
        checkpoint.read(prev)
    header = json.loads(str(data["header"]))
    header["meta"]["plain"]["sim.step_count"] += 1  # the metadata altered after writing
    np.savez(prev, **dict(data, header=np.array(json.dumps(header))))
    with pytest.raises(ValueError, match=r"checksum mismatch"):
        checkpoint.read(prev)
    with pytest.raises(ValueError, match=r"checkpoint.npz'.*; checkpoint .*checkpoint-previous.npz': checksum"):
        checkpoint.read_latest(tmp_path)  # neither is usable: both problems named


def test_runaway_kinetic_energy_stops_the_test_with_a_diagnosis(base):
    tx = _tx(base, "drained-compression")
    p = tx.sim.particles
    rng = np.random.default_rng(0)
    tx.sim.damping = 0.0  # nothing dissipates the energy given below: a run that has blown up
    p.vel[:] = rng.normal(size=p.vel.shape)
    p.omega[:] = 0.0
    p.vel *= np.sqrt(100.0 * tx.energy_ref / measure.kinetic_energy(p))
    assert measure.kinetic_energy(p) == pytest.approx(100.0 * tx.energy_ref)  # 100 × the stored elastic energy
    start = tx.sim.step_count
    with pytest.raises(SimulationError, match=r"runaway kinetic energy: [0-9.]+ × the elastic energy") as e:
        tx.run(0.01)
    assert e.value.step - start <= Triaxial.CHECK_EVERY and len(e.value.bodies) == 1
    with pytest.raises(ValueError, match=r"kinetic_limit = 0.0"):
        Triaxial(copy.deepcopy(base), "drained-compression", 100e3, kinetic_limit=0.0)


def test_a_tuning_store_replays_finished_compactions_exactly(tmp_path):
    from grainlab.lab import packing, preparation

    radius = packing.uniform_radii(150, 1e-3, 1.7, np.random.default_rng(1))
    args = (radius, 0.475, 100e3, gl.ContactLaw())  # between the μ = 0 and μ = 0.1 porosities: two or more tries
    key = {"what": "this test", "seed": 4}
    first, prep1 = preparation.prepare_isotropic(*args, seed=4, store=checkpoint.TuningStore(tmp_path / "t.npz", key))
    assert checkpoint.TuningStore(tmp_path / "t.npz", {**key, "seed": 5}).tries == {}  # other inputs: not used
    store = checkpoint.TuningStore(tmp_path / "t.npz", key)
    assert len(store.tries) == len(prep1.tries) >= 2 and store.damaged is None
    again, prep2 = preparation.prepare_isotropic(*args, seed=4, store=store)
    assert store.replayed == len(prep1.tries) and prep2.tries == prep1.tries  # nothing recomputed
    np.testing.assert_array_equal(again.particles.pos, first.particles.pos)
    np.testing.assert_array_equal(again.contacts.fs, first.contacts.fs)
    (tmp_path / "t.npz").write_bytes(b"damaged")
    store = checkpoint.TuningStore(tmp_path / "t.npz", key)
    assert "not a readable grainlab checkpoint" in store.damaged and not store.tries  # redone from the seed


def test_a_checkpoint_of_before_the_facet_cache_gets_empty_facet_columns():
    """grainlab 0.5's checkpoints hold 2 hint columns per polyhedral pair row (the support vertices); on
    restore the facet columns are added empty (−1), so the next query starts from the support hints alone."""
    from grainlab.engine.contacts import HINT_COLS, ContactStore

    c = ContactStore.empty(3, cached=True)
    c.hint = np.array([[4, 7], [0, 2]], np.int64)
    checkpoint._widen_hints(c)
    assert c.hint.shape == (2, HINT_COLS) and c.hint.dtype == np.int64 and c.hint.flags.c_contiguous
    np.testing.assert_array_equal(c.hint[:, :2], [[4, 7], [0, 2]])
    assert np.all(c.hint[:, 2:] == -1)
    before = c.hint.copy()
    checkpoint._widen_hints(c)  # a current checkpoint: unchanged
    np.testing.assert_array_equal(c.hint, before)
