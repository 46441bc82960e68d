"""The ensemble integrator (runtime/native/csrc/ensemble.c, runtime.transient.ensemble):
each lane is its own run (trajectory, status, counts) whatever its neighbours and K."""
from __future__ import annotations

import numpy as np
import pytest

from runtime.scene.scene import load_scene
from runtime.transient.ensemble import plan, simulate_many
from runtime.transient.simulate import model_for, simulate

TAUS = (5.0, 2.0, 8.0, 3.5, 6.5, 1.0)     # distinct points: different trajectories and step counts


@pytest.fixture(scope="module")
def base():
    sc = load_scene("scenes/torque5_hoc.toml")
    return sc.replace({"modes.Nx": 2, "modes.Ny": 3, "time.t_end": 0.6, "time.n_out": 61,
                       "output.plots": False, "output.csv": False})


@pytest.fixture(scope="module")
def points(base):
    scenes = [base.replace({"motion.tau0": v}) for v in TAUS]
    return scenes, [simulate(s) for s in scenes]


def _close(a, b, rtol):
    peak = max(np.max(np.abs(b.tip)), 1e-30)
    return np.max(np.abs(a.tip - b.tip)) <= 10 * rtol * peak and np.max(np.abs(a.Omega - b.Omega)) <= \
        10 * rtol * max(np.max(np.abs(b.Omega)), 1e-30)


def test_each_lane_is_its_single_run(base, points):
    scenes, singles = points
    many = simulate_many(scenes, lanes=4)           # 6 points in 4 lanes: two lanes are refilled
    rtol = base.integrator.rtol
    assert model_for(base).solver == "cholesky"      # hoc: a lane is the one-point arithmetic
    for s, one, res in zip(scenes, singles, many):
        assert res.status == one.status == "ok", res.message
        assert res.t.shape == one.t.shape
        assert _close(res, one, rtol), s.motion.tau0
        assert res.peak_tip[0] == one.peak_tip[0]
        # the same kernel arithmetic: the same steps, evaluations and bits
        assert (res.nstep, res.nfev) == (one.nstep, one.nfev)
        for name in ("q", "qd", "Omega", "theta", "tip"):
            assert np.array_equal(getattr(res, name), getattr(one, name)), name
        assert res.diagnostics["ensemble"]["lanes"] == 4
    # the points took different step sequences: a shared step size could not give these counts
    assert len({r.nstep for r in many}) > 1
    assert {r.diagnostics["ensemble"]["lane"] for r in many} == {0, 1, 2, 3}


def test_lane_mapping_and_lane_count_do_not_matter(points):
    scenes, _ = points
    a = simulate_many(scenes, lanes=2)
    b = simulate_many(scenes[::-1], lanes=4)[::-1]      # other neighbours, other lanes, other K
    for x, y in zip(a, b):
        assert np.array_equal(x.q, y.q) and np.array_equal(x.Omega, y.Omega)
        assert (x.nstep, x.nfev) == (y.nstep, y.nfev)


def test_a_diverging_lane_stops_alone(base, points):
    scenes, singles = points
    wild = base.replace({"motion.tau0": 5e4})
    ref = simulate(wild)
    assert ref.status == "diverged"
    many = simulate_many([scenes[0], wild, scenes[1], scenes[2]], lanes=4)
    assert many[1].status == ref.status and many[1].nstep == ref.nstep
    assert many[1].message.split(" at t =")[0] == ref.message.split(" at t =")[0]
    assert many[1].t_stop == pytest.approx(ref.t_stop, rel=1e-6)
    for res, one in zip([many[0], many[2], many[3]], singles[:3]):
        assert res.status == "ok"
        assert _close(res, one, base.integrator.rtol)
        assert res.nstep == one.nstep


def test_what_runs_alone(base):
    dopri = base.replace({"integrator.method": "dopri5"})
    foac = base.replace({"model.order": "foac"})          # a block solve one point at a time
    groups, alone = plan([base, dopri, foac])
    assert sorted(alone) == [1, 2] and "DOP853" in alone[1] and "block solve" in alone[2]
    one, many = simulate(foac), simulate_many([foac])[0]
    assert np.array_equal(one.q, many.q) and "alone" in many.diagnostics["ensemble"]
    assert [v for v in groups.values()] == [[0]]
    (res,) = simulate_many([dopri], lanes=4)
    assert res.status == "ok" and "alone" in res.diagnostics["ensemble"]


def test_lane_counts_and_pauses_do_not_change_a_run(points):
    # K = 1 (one lane per kernel call), K = 8 (two blocks of the SIMD width, their mass
    # matrices factored side by side; two lanes idle) and a pause after about every step
    # attempt: each point is still its single run, bit for bit and count for count
    scenes, singles = points
    for kw in ({"lanes": 1}, {"lanes": 8}, {"lanes": 4, "pause": 1}):
        for res, one in zip(simulate_many(scenes, **kw), singles):
            assert res.status == one.status == "ok", kw
            assert (res.nstep, res.nfev) == (one.nstep, one.nfev), kw
            for name in ("q", "qd", "Omega", "theta"):
                assert np.array_equal(getattr(res, name), getattr(one, name)), (kw, name)


def test_no_lane_waits_for_its_neighbours(points):
    # every iteration evaluates each lane that has a point, and a lane takes the next point
    # as soon as its own is done: the iterations are exactly the evaluations of the busiest
    # lane (a lane evaluating only when its neighbours do, e.g. the dense output stages of
    # one lane's step, or f(t_new, y_new) after another lane's rejected step, would need more)
    scenes, _ = points
    many = simulate_many(scenes, lanes=4)
    per_lane: dict = {}
    for res in many:
        d = res.diagnostics["ensemble"]
        per_lane[d["lane"]] = per_lane.get(d["lane"], 0) + res.nfev
    assert many[0].diagnostics["ensemble"]["batches"] == max(per_lane.values())
