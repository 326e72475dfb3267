"""The fused native DEM kernels (foulingjax.dem.native) against the pure-JAX kernels they
replace on the CPU: the same forces, torques, spring histories and contact flags (an
independent implementation of the same formulas), the same neighbour ids, the same
gradients; and a clean fallback when they cannot be built."""

import shutil

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax import lax

from foulingjax import dem
from foulingjax.dem import native

pytestmark = pytest.mark.skipif(shutil.which("c++") is None and shutil.which("g++") is None,
                                reason="no C++ compiler: the engine uses the JAX kernels")


def test_native_kernels_build_where_a_compiler_exists():
    st = native.status()
    assert st["ok"], st["why"]


def _scene(n=600, seed=0, periodic=(True, True, True), friction=0.4):
    """A polydisperse, overlapping, moving, spinning packing with some inactive and
    fixed particles, run a few steps so that springs carry history."""
    rng = np.random.default_rng(seed)
    L = 9.0
    box = tuple(L if p else None for p in periodic)
    radius = jnp.asarray(rng.uniform(0.35, 0.6, n))
    parts = dem.make_particles(radius, 1.0 + 0.5 * rng.uniform(size=n))
    pos = jnp.asarray(rng.uniform(0.5, L - 0.5, (n, 3)))
    vel = jnp.asarray(rng.normal(0, 0.5, (n, 3)))
    active = jnp.asarray(rng.uniform(size=n) > 0.05)
    fixed = jnp.asarray(rng.uniform(size=n) < 0.1)
    law = dem.ContactLaw("hooke", stiffness=2e3, restitution=0.6, friction=friction,
                         tangential_damping=0.3)
    nb_box = (L, L, L)
    disp, shift = dem.make_space(jnp.asarray(nb_box))
    nfn = dem.make_neighbor_fn(disp, nb_box, 1.2, 0.3, capacity_multiplier=1.5, builder="sorted")
    nbrs = nfn.allocate(pos)
    st = dem.init_state(pos, nbrs, 0, velocity=vel, active=active, fixed=fixed)
    st = st._replace(omega=jnp.asarray(rng.normal(0, 0.5, (n, 3))))
    # springs with history: a few steps of the JAX kernel
    init, step = dem.velocity_verlet(dem.ForceField(contact=law, backend="xla"), box, shift, parts, 2e-4)
    st = lax.fori_loop(0, 30, lambda i, s: step(s), init(st))
    return st, parts, law, box


@pytest.mark.parametrize("periodic,friction", [((True, True, True), 0.4), ((True, False, True), 0.4),
                                               ((True, True, True), 0.0)])
def test_pair_kernel_matches_the_jax_kernel(periodic, friction):
    st, parts, law, box = _scene(periodic=periodic, friction=friction)
    assert int(jnp.sum(st.touching)) > 100  # many contacts, sticking and sliding
    assert float(jnp.max(jnp.abs(st.history))) > 0 or friction == 0
    out = {}
    for be in ("xla", "native"):
        ff = dem.ForceField(contact=law, backend=be)
        fn = jax.jit(lambda s: dem.make_force_fn(ff, box, parts)(s.position, s.velocity, s.omega, s, 2e-4))
        out[be] = [np.asarray(a) for a in fn(st)[:4]]
    for name, a, b in zip(("force", "torque", "history", "touching"), out["xla"], out["native"]):
        if a.dtype == bool:
            np.testing.assert_array_equal(a, b, err_msg=name)
        else:
            np.testing.assert_allclose(b, a, rtol=1e-11, atol=1e-11 * np.max(np.abs(a)) + 1e-300,
                                       err_msg=name)


def test_native_rollout_gradient_equals_the_jax_gradient():
    """d(kinetic energy after 40 steps)/d(restitution, stiffness, initial velocities):
    the native forward pass with JAX tangents gives the JAX kernel's derivatives."""
    st, parts, law, box = _scene(n=300, seed=3)
    _, shift = dem.make_space(jnp.asarray((9.0, 9.0, 9.0)))

    def ke(be, e, k, v):
        lw = law._replace(restitution=e, stiffness=k)
        init, step = dem.velocity_verlet(dem.ForceField(contact=lw, backend=be), box, shift, parts, 2e-4)
        s = lax.fori_loop(0, 40, lambda i, s: step(s), init(st._replace(velocity=v)))
        return dem.kinetic_energy(s, parts)

    args = (0.6, 2e3, st.velocity)
    g = {be: jax.jit(jax.grad(lambda *a, be=be: ke(be, *a), argnums=(0, 1, 2)))(*args) for be in ("xla", "native")}
    for a, b in zip(g["xla"], g["native"]):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-9, atol=1e-12)
    # and the native value itself against central differences in e
    h = 1e-6
    f = jax.jit(lambda e: ke("native", e, 2e3, st.velocity))
    fd = (float(f(0.6 + h)) - float(f(0.6 - h))) / (2 * h)
    np.testing.assert_allclose(float(g["native"][0]), fd, rtol=1e-5)


def test_native_neighbor_builder_gives_the_sorted_builder_ids_and_flags_overflow():
    rng = np.random.default_rng(5)
    n, R, L = 3000, 0.5, 17.0
    box = (L, L, L)
    pos = jnp.asarray(rng.uniform(0, L, (n, 3)), jnp.float32)
    disp, _ = dem.make_space(jnp.asarray(box))
    nat = dem.make_neighbor_fn(disp, box, 2 * R, 0.3, builder="native")
    ref = dem.make_neighbor_fn(disp, box, 2 * R, 0.3, builder="sorted")
    nb_n, nb_r = nat.allocate(pos), ref.allocate(pos)
    moved = jnp.mod(pos + jnp.asarray(rng.normal(0, 0.1, (n, 3)), jnp.float32), L)
    a, b = nat.update(nb_n, moved), ref.update(nb_r, moved)
    np.testing.assert_array_equal(np.asarray(a.idx), np.asarray(b.idx))  # same ids, same order
    assert not bool(a.did_buffer_overflow)
    # independent check: every pair closer than the cutoff is listed
    p = np.asarray(moved, float)
    d = p[:, None, :] - p[None, :, :]
    d -= L * np.floor(d / L + 0.5)
    close = (np.sum(d * d, -1) < (2 * R + 0.3) ** 2) & ~np.eye(n, dtype=bool)
    idx = np.asarray(a.idx)
    listed = np.zeros((n, n), bool)
    rows = np.repeat(np.arange(n), idx.shape[1])
    ok = idx.ravel() < n
    listed[rows[ok], idx.ravel()[ok]] = True
    np.testing.assert_array_equal(listed, close)
    # more neighbours than slots is an overflow, never a silent truncation
    crowd = moved.at[:40].set((jnp.full((40, 3), 8.0) + 0.01 * jnp.arange(40.0)[:, None] / 40).astype(jnp.float32))
    assert bool(nat.update(nb_n, crowd).did_buffer_overflow)


def test_native_skin_check_equals_the_jax_one():
    from foulingjax.dem.engine import _max_disp2

    rng = np.random.default_rng(2)
    p = jnp.asarray(rng.uniform(0, 10, (500, 3)), jnp.float32)
    q = jnp.mod(p + jnp.asarray(rng.normal(0, 0.3, (500, 3)), jnp.float32), 10.0)
    for lengths in ((10.0, 10.0, 10.0), (10.0, None, 10.0)):
        assert float(native.max_disp2(p, q, lengths)) == pytest.approx(float(_max_disp2(p, q, lengths)), rel=1e-6)


def test_backend_errors_and_fallback(monkeypatch, tmp_path):
    with pytest.raises(ValueError, match="backend must be one of"):
        native.resolve_backend("fast", dem.ContactLaw("hooke"), None)
    with pytest.raises(ValueError, match="'hertz'"):
        native.resolve_backend("native", dem.ContactLaw("hertz"), None)
    with pytest.raises(ValueError, match="pair force"):
        native.resolve_backend("native", dem.ContactLaw("hooke"), lambda h, a, b: h)
    # a failed build (no compiler): "auto" falls back to the JAX kernels and says why
    saved = dict(native._STATE)
    try:
        native._STATE.update(tried=False, ok=False)
        monkeypatch.setenv("FOULINGJAX_CACHE", str(tmp_path))
        monkeypatch.setenv("CXX", "/nonexistent/c++")
        assert native.resolve_backend("auto", dem.ContactLaw("hooke"), None) == "xla"
        assert not native.status()["ok"] and "nonexistent" in native.status()["why"]
        with pytest.raises(RuntimeError, match="could not be built"):
            native.resolve_backend("native", dem.ContactLaw("hooke"), None)
    finally:
        native._STATE.clear()
        native._STATE.update(saved)


def test_kernels_refuse_indices_and_shapes_out_of_bounds():
    """A neighbour index outside [0, N] or buffers of the wrong shape stop the call with
    an error instead of reading or writing outside a buffer."""
    assert native.available()
    n, k = 4, 3
    pos = jnp.asarray(np.random.default_rng(0).uniform(0, 3, (n, 3)))
    z3, zk = jnp.zeros((n, 3)), jnp.zeros((3, n, k))
    args = dict(vel=z3, omg=z3, hist=zk, touching=jnp.zeros((n, k), bool), radius=jnp.full(n, 0.5),
                mass=jnp.ones(n), active=jnp.ones(n, bool), fixed=jnp.zeros(n, bool),
                params=jnp.asarray([1e3, 0.5, 0.3, 0.5, 0.3, 1e-3, 3.0, 3.0, 3.0]))

    def call(idx, p=pos):
        return native._ffi(p, args["vel"], args["omg"], idx, args["hist"], args["touching"], args["radius"],
                           args["mass"], args["active"], args["fixed"], args["params"], 1)

    good = jnp.full((n, k), n, jnp.int32).at[0, 0].set(1).at[1, 0].set(0)
    jax.block_until_ready(call(good))
    with pytest.raises(Exception, match="outside"):
        jax.block_until_ready(call(good.at[2, 1].set(-1)))
    with pytest.raises(Exception, match="outside"):
        jax.block_until_ready(call(good.at[2, 1].set(n + 7)))
    with pytest.raises(Exception, match="max_disp2"):
        jax.block_until_ready(native.max_disp2(pos, pos[:2], (3.0, 3.0, 3.0)))
