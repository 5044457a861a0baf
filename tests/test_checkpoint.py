"""Checkpoints: data only (no pickle), refused with a clear error when they do not fit, and a
resumed run equal to the uninterrupted one."""

import json
import pickle
from dataclasses import fields

import numpy as np
import pandas as pd
import pytest

import cases.harness as harness
from cases.harness import input_hash, run_case
from cases.probes import ModeAmplitude, PressureProbes, SlideProfiles, Snapshots, WaveGauges
from cases.registry import get_case
from cases.vtk import VtkSnapshots
from solver.neighbours import sort_by_cell
from solver.particles import ParticleSet
from solver.rigid import PlanarContact, RigidBodySpec
from solver.simulation import (
    CheckpointError,
    Checkpointing,
    read_checkpoint,
    simulate,
)
from tests.conftest import box_scene
from tests.test_rigid_coupling import square, tank_scene

# Below any step's wall time: a checkpoint after every step.
EVERY_STEP_S = 1e-9


def interrupt_after(n_samples):
    """An ``on_sample`` hook that stops the run at its n-th sample as Ctrl-C would. The sample
    comes before that step's checkpoint: the last checkpoint is one step older, as after a
    kill."""
    seen = []

    def hook(view):
        seen.append(view.t)
        if len(seen) == n_samples:
            raise KeyboardInterrupt

    return hook


def every_observer(tmp_path, t_end):
    # 61 samples: closer than a step, so that every step ends on one and the checkpoint before
    # the interruption is at a sample time, which a resumed run must not sample twice
    times = np.linspace(0.0, t_end, 61)
    return [
        PressureProbes({"P": (0.05, 0.02)}, times, exact=lambda xy: 1000.0 * 9.81 * xy[:, 1]),
        Snapshots(times[::10]),
        WaveGauges({"G": 0.05}, times, 0.05, (0.0, 0.1), 0.001),
        ModeAmplitude(2.0 * np.pi / 0.1, times),
        SlideProfiles(
            np.array([0.03, 0.07]), times[30:], (0,), np.zeros_like, (0.0, 0.1), 0.001, times
        ),
        VtkSnapshots(times[::20], tmp_path / "vtk"),
    ]


def records(observers):
    """What each observer hands to the metrics, as data frames."""
    probes, snaps, gauges, mode, profiles, vtk = observers
    return [
        probes.frame(),
        pd.concat({t: f for t, f in snaps.frames.items()}),
        gauges.frame(),
        mode.frame(),
        profiles.frame(),
        profiles.extent_frame(),
        pd.DataFrame(vtk.written),
    ]


def standing_wave(integrator="rkl2"):
    # moving water: by the checkpoint its particles have left the order of their last cell
    # sort; RKL2: the first split step after the resume reads the saved rates
    case = get_case("standing-wave")
    return case.build(case.resolve("smoke", sets={"viscous_integrator": integrator}))


def floating_box():
    body = RigidBodySpec("box", square(0.2, 0.2, 0.16, 0.08), 700.0, PlanarContact((), 0.0, 0.04))
    return tank_scene(0.6, 0.4, 0.04, body)


@pytest.mark.parametrize(("make_scene", "t_end"), [(standing_wave, 0.1), (floating_box, 0.03)])
def test_a_resumed_run_repeats_the_uninterrupted_run_bit_for_bit(make_scene, t_end, tmp_path):
    ref, ref_obs = make_scene(), every_observer(tmp_path / "ref", t_end)
    ref_summary = simulate(ref, t_end, ref_obs, progress=False)
    ck = tmp_path / "run.npz"
    with pytest.raises(KeyboardInterrupt):
        simulate(
            make_scene(),
            t_end,
            every_observer(tmp_path / "run", t_end),
            progress=False,
            checkpointing=Checkpointing(str(ck), EVERY_STEP_S),
            on_sample=interrupt_after(30),
        )
    part, part_obs = make_scene(), every_observer(tmp_path / "run", t_end)
    saved = read_checkpoint(ck).arrays
    summary = simulate(part, t_end, part_obs, progress=False, resume_from=ck)
    for a, b in zip(records(ref_obs), records(part_obs), strict=True):
        pd.testing.assert_frame_equal(a, b, check_exact=True)
    for f in fields(ParticleSet):
        assert np.array_equal(getattr(ref.particles, f.name), getattr(part.particles, f.name))
    # the summary too: counters, limiter histogram, conservation and body histories
    np.testing.assert_equal(
        {k: v for k, v in vars(summary).items() if k != "wall_s"},
        {k: v for k, v in vars(ref_summary).items() if k != "wall_s"},
    )
    if make_scene is standing_wave:
        # what makes this test able to fail: sorted where they are now, the particles would
        # take another order (and sum in another order) than the interrupted run's
        num = part.numerics
        order = sort_by_cell(
            saved["particles.x"], saved["particles.y"], part.bounds, num.support_m * (1 + num.skin)
        )
        assert not np.array_equal(order, np.arange(len(order)))


def test_a_checkpoint_between_samples_carries_the_deferred_viscous_half_step(tmp_path):
    # samples 20 ms apart, about 9 steps: between them a split step of rkl2_merged leaves its
    # trailing viscous half step pending (RK4Integrator.step), and the checkpoint before the
    # interruption is written with one pending; a resume that dropped it would differ
    t_end = 0.1
    times = np.linspace(0.0, t_end, 6)

    def observers():
        return [PressureProbes({"P": (0.05, 0.02)}, times), ModeAmplitude(2.0 * np.pi / 0.1, times)]

    ref, ref_obs = standing_wave("rkl2_merged"), observers()
    simulate(ref, t_end, ref_obs, progress=False)
    ck = tmp_path / "run.npz"
    with pytest.raises(KeyboardInterrupt):
        simulate(
            standing_wave("rkl2_merged"),
            t_end,
            observers(),
            progress=False,
            checkpointing=Checkpointing(str(ck), EVERY_STEP_S),
            on_sample=interrupt_after(4),
        )
    assert read_checkpoint(ck).meta["pending_viscous_s"] > 0.0
    part, part_obs = standing_wave("rkl2_merged"), observers()
    simulate(part, t_end, part_obs, progress=False, resume_from=ck)
    for a, b in zip(ref_obs, part_obs, strict=True):
        pd.testing.assert_frame_equal(a.frame(), b.frame(), check_exact=True)
    for f in fields(ParticleSet):
        assert np.array_equal(getattr(ref.particles, f.name), getattr(part.particles, f.name))


def test_a_resumed_case_run_equals_the_uninterrupted_one(tmp_path, monkeypatch):
    # Bit for bit (with NUMBA_NUM_THREADS=1, as measured): the resumed run repeats the
    # uninterrupted run's steps with the same particle order, the same neighbour lists (rebuilt
    # at the positions they were built at) and the same scratch arrays, so every sum is taken
    # in the same order. Re-sorting at the resumed positions instead moved the particles by
    # ~1e-13 m and a metric in its 14th digit.
    case = get_case("stratified-column")
    # the pressure metrics average over [2 s, t_end]: stopping at 2.15 s, with checkpoints a
    # few hundredths of a second apart, leaves them resting on records from both sides
    params = case.resolve("smoke", sets={"t_end": "2.2"})
    scenes = []

    def spy(on_sample=None):
        def run(scene, t_end, observers, **kw):
            scenes.append(scene)
            return simulate(scene, t_end, observers, on_sample=on_sample, **kw)

        return run

    monkeypatch.setattr(harness, "simulate", spy())
    ref = run_case(case, params, tmp_path / "ref", tier="smoke", progress=False)
    out = tmp_path / "run"
    monkeypatch.setattr(harness, "simulate", spy(interrupt_after(216)))
    with pytest.raises(KeyboardInterrupt):
        # every 0.1 s: a few dozen checkpoints (~30 ms each) before the interruption at ~3.5 s
        run_case(case, params, out, tier="smoke", progress=False, checkpoint_every_s=0.1)
    ck = out / "checkpoint.npz"
    assert ck.exists() and not (out / "result.json").exists()
    with np.load(ck, allow_pickle=False) as npz:  # data only: loads without pickle
        meta = json.loads(npz["meta"].tobytes().decode())
        assert len(npz["particles.x"]) == len(scenes[0].particles)
    assert meta["tag"] == input_hash(case, params) and 0.0 < meta["t"] < params["t_end"]
    monkeypatch.setattr(harness, "simulate", spy())
    res = run_case(case, params, out, tier="smoke", progress=False, resume=True)
    assert res["resumed_at_t"] == meta["t"] and not ck.exists()
    for key in ("metrics", "status", "n_steps", "t_reached", "dt_limiters", "events"):
        np.testing.assert_equal(res[key], ref[key])  # NaN-aware, exact
    ref_pt, res_pt = scenes[0].particles, scenes[-1].particles
    for f in fields(ParticleSet):
        assert np.array_equal(getattr(ref_pt, f.name), getattr(res_pt, f.name)), f.name


@pytest.fixture
def checkpoint(tmp_path):
    ck = tmp_path / "run.npz"
    simulate(
        box_scene(0.1, 0.05, 0.01),
        0.005,
        progress=False,
        checkpointing=Checkpointing(str(ck), 0.0, tag="inputs-a"),
    )
    return ck


def test_a_checkpoint_of_other_inputs_or_another_scene_is_refused(checkpoint):
    with pytest.raises(CheckpointError, match="other inputs") as err:
        simulate(
            box_scene(0.1, 0.05, 0.01),
            0.01,
            progress=False,
            checkpointing=Checkpointing(str(checkpoint), tag="inputs-b"),
            resume_from=checkpoint,
        )
    assert str(checkpoint) in str(err.value) and "'inputs-a'" in str(err.value)
    wider = box_scene(0.2, 0.05, 0.01)
    before = wider.particles.x.copy()
    with pytest.raises(CheckpointError, match="another scene: it has 146 ghost particles"):
        simulate(wider, 0.01, progress=False, resume_from=checkpoint)
    assert np.array_equal(wider.particles.x, before)  # the scene is untouched


def test_a_corrupt_or_pickled_checkpoint_is_refused_naming_the_file(checkpoint, tmp_path):
    cut = tmp_path / "cut.npz"
    cut.write_bytes(checkpoint.read_bytes()[:2000])
    old = tmp_path / "old.ckpt"  # the former pickle format: never unpickled
    old.write_bytes(pickle.dumps({"t": 0.0}))
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, x=np.zeros(3))
    for path in (cut, old, foreign):
        with pytest.raises(CheckpointError, match="unreadable") as err:
            read_checkpoint(path)
        assert str(path) in str(err.value)
    with pytest.raises(CheckpointError, match="no such file"):
        read_checkpoint(tmp_path / "missing.npz")


def test_the_harness_discards_a_foreign_checkpoint_and_starts_over(checkpoint, tmp_path, capsys):
    case = get_case("hydrostatic-tank")
    params = case.resolve("smoke", sets={"t_end": "0.1"})
    out = tmp_path / "tank"
    out.mkdir()
    (out / "checkpoint.npz").write_bytes(checkpoint.read_bytes())
    res = run_case(case, params, out, tier="smoke", progress=False, resume=True)
    err = capsys.readouterr().err
    assert "other inputs" in err and "discarded, the run starts over" in err
    assert res["status"] == "ok" and res["resumed_at_t"] is None
    assert res["t_reached"] == pytest.approx(0.1) and not (out / "checkpoint.npz").exists()
