"""The simulation layer on its own: step controllers, events, the overflow protocol and
the driver's bookkeeping (foulingjax.simulation)."""

from collections import namedtuple

import jax.numpy as jnp
import numpy as np
import pytest

from foulingjax import dem
from foulingjax import simulation as sim

Fake = namedtuple("Fake", "position velocity active fixed")


def _host(pos, active):
    pos = np.asarray(pos, float)
    st = Fake(pos, np.zeros_like(pos), np.asarray(active, bool), np.zeros(len(pos), bool))
    return sim.HostState(st)


def test_cap_controller_refuses_a_capped_block_and_grows_back():
    c = sim.CapController(tolerance=0.01, calm=3, max_halvings=2)
    cs = c.init()
    ok, scale, cs = c.adapt(cs, 10, 1000)
    assert (ok, scale) == (True, 1.0)                # 1 %: at the tolerance, accepted
    ok, scale, cs = c.adapt(cs, 11, 1000)
    assert (ok, scale) == (False, 0.5)               # above it: refused, rerun at half the step
    ok, scale, cs = c.adapt(cs, 11, 1000)
    assert (ok, scale) == (False, 0.25)
    ok, scale, cs = c.adapt(cs, 500, 1000)
    assert (ok, scale) == (True, 0.25)               # the smallest step: accepted although capped
    seq = []
    for _ in range(3):
        ok, scale, cs = c.adapt(cs, 0, 1000)
        seq.append((ok, scale))
    assert seq == [(True, 0.25), (True, 0.25), (True, 0.5)]
    ok, scale, cs = c.adapt(cs, 1, 1000)
    assert (ok, scale) == (True, 0.5)                # a capped step restarts the calm count
    for _ in range(12):
        ok, scale, cs = c.adapt(cs, 0, 1000)
    assert scale == 1.0                               # never above dt
    assert c.rejected(cs) == 2


def test_cap_controller_refuses_bad_settings():
    for kw in ({"tolerance": -0.1}, {"tolerance": float("nan")}, {"calm": 0}, {"max_halvings": 2.5}):
        with pytest.raises(ValueError):
            sim.CapController(**kw)


def test_step_limits_refuse_an_unstable_step():
    sim.check_step_limits(0.9e-6, {"particle relaxation time": (1e-6, 1.0)})
    with pytest.raises(dem.StabilityError, match="particle relaxation time.*largest stable step is 1e-06"):
        sim.check_step_limits(2e-6, {"particle relaxation time": (1e-6, 1.0)})
    with pytest.raises(dem.StabilityError, match="contact time"):
        sim.check_step_limits(2e-7, {"contact time": (1e-6, 0.1)})
    with pytest.raises(ValueError, match="positive"):
        sim.check_step_limits(float("nan"), {})


def test_injection_that_cannot_be_placed_stays_pending():
    # one active particle sits on the only place the sampler offers
    host = _host([[1.0, 1.0, 1.0], [9.0, 9.0, 9.0], [9.0, 9.0, 8.0]], [True, False, False])
    inj = sim.Injection(interval=1.0, sample=lambda rng: (np.array([1.0, 1.0, 1.5]), None), clearance=2.0,
                        patience=3, next_slot=1)
    rng = np.random.default_rng(0)
    assert inj(host, 0.0, 0.5, rng) is None
    assert inj.n_injected == 0 and inj.next_time == 0.0 and not host.changed   # pending, not dropped
    # the blocker leaves: the pending injection is placed at the next block
    host.active[0] = False
    assert inj(host, 0.5, 0.5, rng) is None
    assert inj.n_injected == 1 and host.active[1] and host.changed and inj.next_time == 1.0
    np.testing.assert_allclose(host.position[1], [1.0, 1.0, 1.5])


def test_injection_stops_when_the_inlet_stays_blocked_and_when_slots_run_out():
    host = _host([[1.0, 1.0, 1.0], [9.0, 9.0, 9.0]], [True, False])
    inj = sim.Injection(interval=1.0, sample=lambda rng: (np.array([1.0, 1.0, 1.5]), None), clearance=2.0,
                        patience=3, next_slot=1)
    rng = np.random.default_rng(0)
    reasons = [inj(host, 0.0, 0.5, rng) for _ in range(4)]
    assert reasons == [None, None, None, "inlet_blocked"]
    full = _host([[1.0, 1.0, 1.0], [5.0, 5.0, 5.0]], [True, True])
    inj = sim.Injection(interval=1.0, sample=lambda rng: (np.array([9.0, 9.0, 9.0]), None), clearance=1.0,
                        next_slot=2)
    assert inj(full, 0.0, 0.5, rng) == "n_max"


def test_injection_clearance_uses_the_periodic_image():
    # 0.2 and 9.9 are 0.3 apart across a period of 10, not 9.7
    host = _host([[0.0, 0.2, 0.0], [5.0, 5.0, 5.0]], [True, False])
    inj = sim.Injection(interval=1.0, sample=lambda rng: (np.array([0.0, 9.9, 0.0]), None), clearance=1.0,
                        periodic=(None, 10.0, None), tries=3, next_slot=1)
    inj(host, 0.0, 0.5, np.random.default_rng(0))
    assert inj.n_injected == 0
    inj = sim.Injection(interval=1.0, sample=lambda rng: (np.array([0.0, 9.9, 0.0]), None), clearance=1.0,
                        tries=3, next_slot=1)
    inj(host, 0.0, 0.5, np.random.default_rng(0))
    assert inj.n_injected == 1


def test_outlet_parks_leaving_particles():
    park = np.array([[20.0, 0, 0], [21.0, 0, 0], [22.0, 0, 0]])
    host = _host([[5.0, 0, 0], [11.0, 0, 0], [12.0, 0, 0]], [True, True, False])
    host.velocity[:] = 1.0
    sim.Outlet(10.0, park)(host, 0.0, 1.0, None)
    np.testing.assert_array_equal(host.active, [True, False, False])
    np.testing.assert_allclose(host.position[1], park[1])
    assert np.all(host.velocity[1] == 0.0) and np.all(host.velocity[0] == 1.0)
    np.testing.assert_allclose(host.position[2], [12.0, 0, 0])        # inactive: untouched


def _brute_pairs(pos, box, cutoff):
    d = pos[:, None, :] - pos[None, :, :]
    d -= box * np.round(d / box)
    r = np.sqrt((d**2).sum(-1))
    np.fill_diagonal(r, np.inf)
    return {(i, j) for i, j in zip(*np.nonzero(r < cutoff))}


def test_reallocation_keeps_every_pair_and_its_history():
    rng = np.random.default_rng(3)
    n, R = 200, 0.5
    box = np.array([30.0, 30.0, 30.0])
    disp, _ = dem.make_space(jnp.asarray(box))
    nfn = dem.make_neighbor_fn(disp, box, 2 * R, 0.3, capacity_multiplier=1.0)
    nbrs = nfn.allocate(jnp.asarray(rng.uniform(0, 30.0, (n, 3))))
    dense = jnp.asarray(12.0 + rng.uniform(0, 6.0, (n, 3)))
    st = dem.init_state(dense, nbrs, 0)
    upd = nfn.update(nbrs, dense)
    assert bool(upd.did_buffer_overflow)              # the old capacity cannot hold the dense state
    # tag every slot's tangential history with the pair's ids, on a list that holds them all
    big = nfn.allocate(dense, extra_capacity=8)
    idx = np.asarray(big.idx)
    tag = np.where(idx < n, 1000.0 * np.arange(n)[:, None] + idx, 0.0)
    st = st._replace(idx=big.idx, history=jnp.asarray(np.stack([tag, -tag, 0 * tag])),
                     touching=jnp.asarray(idx < n))
    st2, nb2 = sim.reallocate(nfn, st, extra_capacity=1)
    assert not bool(nb2.did_buffer_overflow)
    new = np.asarray(nb2.idx)
    listed = {(i, int(j)) for i in range(n) for j in new[i] if j < n}
    assert _brute_pairs(np.asarray(dense), box, 2 * R) <= listed
    h = np.asarray(st2.history)
    for i in range(n):
        for k, j in enumerate(new[i]):
            if j < n:
                assert h[0, i, k] == 1000.0 * i + j and h[1, i, k] == -(1000.0 * i + j)


def test_driver_conserves_particles_and_advances_whole_blocks():
    # drifting spheres in a uniform flow (overdamped): injected = in the domain + left
    n, a, L = 40, 0.5, 8.0
    box = (30.0, 6.0, 6.0)
    park, _ = sim.park_lattice(n, 12.0, 6.0, 6.0, 2.5)
    disp, shift = dem.make_space(jnp.asarray(box))
    nfn = dem.make_neighbor_fn(disp, box, 2 * a, 0.6, capacity_multiplier=2.0)
    field_ = dem.ForceField(contact=dem.ContactLaw("hooke", stiffness=1e3, restitution=1.0),
                            drag=dem.Drag(viscosity=1.0, fluid_velocity=lambda x, f: jnp.zeros_like(x).at[:, 0].set(1.0)))
    parts = dem.make_particles(jnp.full(n, a), 1.0)
    _, step = dem.overdamped(field_, box, shift, parts, 0.02, max_step=0.05)
    nbrs = nfn.allocate(jnp.asarray(park))
    st = dem.init_state(jnp.asarray(park), nbrs, 0, active=jnp.zeros(n, bool))
    system = sim.ParticleSystem(dem.make_runner(step, nfn, box, 10), nfn, 0.02, 10, label="test")
    inj = sim.Injection(0.5, lambda rng: (np.array([a, rng.uniform(0, 6), rng.uniform(0, 6)]), None), 2.0 * a,
                        periodic=(None, 6.0, 6.0))
    left = []

    class CountingOutlet(sim.Outlet):
        def __call__(self, host, t, horizon, rng):
            left.append(int((host.active & (host.position[:, 0] > self.x)).sum()))
            return super().__call__(host, t, horizon, rng)

    sol = sim.simulate(system, st, nbrs, 12.0, events=(inj, CountingOutlet(L, park)),
                       save=(sim.SaveSeries({"n": lambda s_, i: int(np.asarray(s_.active).sum()),
                                             "t": lambda s_, i: i["t"]}),),
                       rng=np.random.default_rng(0))
    rec = sol.series()
    # whole blocks until t >= t_end (at most one block past it; float sums of 0.2 may
    # fall a rounding short of 12 after 60 blocks)
    assert sol.stop_reason == "t_end" and sol.blocks == len(rec["t"]) in (60, 61)
    assert 12.0 <= sol.t < 12.0 + 0.2 + 1e-9
    np.testing.assert_allclose(np.diff(rec["t"]), 0.2, rtol=1e-12)
    n_in = int(np.asarray(sol.state.active).sum())
    assert inj.n_injected == n_in + sum(left)
    # the flow carries a particle across L = 8 in about 8 time units: ~ (12 - 8) / 0.5 left
    assert 4 <= sum(left) <= 12 and 12 <= n_in <= 20
