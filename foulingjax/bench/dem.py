"""``foulingjax bench dem``: DEM particle-steps per second, side by side with LAMMPS.

Scene (the same in both codes): N monodisperse spheres (d = 1, density 1) in a periodic
cube at packing fraction 0.4, started on a simple-cubic lattice with Gaussian velocities
(sigma 1), Hookean normal contact k_n = 2e5 with restitution 0.9, tangential spring
k_t = 2/7 k_n with Coulomb friction mu = 0.5 and history, no tangential damping,
dt = t_c / 20, neighbour skin 0.2 d; rotation integrated. In LAMMPS: ``pair_style
gran/hooke/history`` with the same k_n, k_t, gamma_n = c_n / m_eff, gamma_t = 0,
xmu = 0.5, dampflag 0, ``fix nve/sphere``, ``neighbor 0.2 bin``, one MPI rank, read from
the same initial data. LAMMPS is run only when the ``lmp`` executable is found (Debian
package ``lammps``, or ``pip install lammps mpich``, the ``[lammps]`` extra).

The JAX figure is float32 (as a GPU run would use). A profile of one step (force
kernel, neighbour rebuild) is reported with it, so one can see where the time goes.
On the CPU the engine's default pair kernel, neighbour builder and skin check are the
fused native kernels of :mod:`foulingjax.dem.native` (single-threaded, like the one
LAMMPS rank); the pure-JAX (XLA) kernels are timed beside them in the same process.
The JAX run is compiled for the timed number of blocks before it is timed (an earlier
version timed that compile too).
"""

from __future__ import annotations

import os
import platform
import re
import shutil
import subprocess
import tempfile
import time

import numpy as np

PHI = 0.4
KN = 2.0e5
E_REST = 0.9
MU = 0.5
SKIN = 0.2


def _initial(n, seed=0):
    d = 1.0
    L = (n * np.pi / 6 * d**3 / PHI) ** (1 / 3)
    n1 = int(np.ceil(n ** (1 / 3)))
    a = L / n1
    g = np.stack(np.meshgrid(*[np.arange(n1)] * 3, indexing="ij"), -1).reshape(-1, 3)[:n] * a + a / 2
    rng = np.random.default_rng(seed)
    pos = g + rng.uniform(-0.02, 0.02, g.shape)
    vel = rng.normal(0.0, 1.0, g.shape)
    return pos, vel, L


def _params():
    from ..interactions import contact as ck

    m = np.pi / 6.0  # d = 1, density 1
    meff = m / 2
    c = float(ck.hooke_damping_from_restitution(E_REST, KN, meff))
    tc = float(ck.hooke_contact_time(KN, c, meff))
    return m, meff, c, tc / 20.0


def _timed(fn, *a):
    import jax

    t0 = time.perf_counter()
    out = fn(*a)
    jax.block_until_ready(out)
    return out, time.perf_counter() - t0


def run_jax(n, steps, block=20, warm=100, backend="auto"):
    """Time the benchmark scene (module docstring) on this package's DEM engine, float32.

    Lengths in units of the particle diameter, masses of a unit-density sphere (LAMMPS
    ``units lj``-like reduced units).

    Args:
        n: number of spheres.
        steps: timed steps (rounded down to whole blocks, at least one block).
        block: steps per block of the Verlet-skin runner.
        warm: warm-up steps run (and compiled) before the timing.
        backend: the pair kernel, "auto", "native" or "xla" (:mod:`foulingjax.dem.native`).

    Returns:
        A dict with ``particle_steps_per_s``, ``steps``, ``wall_s``,
        ``compile_and_warmup_s``, the profile ``force_ms`` and ``rebuild_ms`` of one
        force evaluation and one neighbour rebuild, ``neighbor_capacity``, ``dt``, ``box``
        (side length), ``kinetic_energy_end``, ``backend`` and ``neighbor_builder``.

    Raises:
        RuntimeError: if the timed run overflowed the neighbour list or violated the skin.
    """
    import jax
    import jax.numpy as jnp

    from .. import dem

    pos, vel, L = _initial(n)
    m, meff, c, dt = _params()
    f32 = jnp.float32
    box = (L, L, L)
    parts = dem.make_particles(jnp.full(n, 0.5, f32), 1.0)
    disp, shift = dem.make_space(jnp.asarray(box, f32))
    law = dem.ContactLaw("hooke", stiffness=KN, restitution=E_REST, friction=MU)
    ff = dem.ForceField(contact=law, backend=backend)
    used = dem.native.resolve_backend(backend, law, None)
    nfn = dem.make_neighbor_fn(disp, box, 1.0, SKIN, capacity_multiplier=1.5,
                               builder="sorted" if used == "xla" else "auto")
    p0 = jnp.asarray(pos, f32)
    nbrs = nfn.allocate(p0)
    st = dem.init_state(p0, nbrs, 0, velocity=jnp.asarray(vel, f32))
    init, step = dem.velocity_verlet(ff, box, shift, parts, dt)
    st = init(st)
    run = dem.make_runner(step, nfn, box, block)
    (st, nbrs, _), t_compile = _timed(run, st, nbrs, max(1, warm // block))
    nb = max(1, steps // block)
    # n_blocks is static: compile for nb blocks first (same start state, so the timed
    # run below gives the same end state), then time a run that only executes
    _, t_compile2 = _timed(run, st, nbrs, nb)
    (st1, nbrs1, bad), t = _timed(run, st, nbrs, nb)
    if bool(nbrs1.did_buffer_overflow) or bool(bad):
        raise RuntimeError("bench dem: neighbour overflow or skin violation in the timed run")
    # profile: one force evaluation, one rebuild
    force_fn = jax.jit(lambda s: dem.make_force_fn(ff, box, parts)(s.position, s.velocity, s.omega, s, dt))
    _timed(force_fn, st1)
    _, t_force = _timed(force_fn, st1)
    upd = jax.jit(lambda nb_, p: nfn.update(nb_, p))
    _timed(upd, nbrs1, st1.position)
    _, t_rebuild = _timed(upd, nbrs1, st1.position)
    ke = float(0.5 * m * np.sum(np.asarray(st1.velocity, np.float64) ** 2))
    return {"particle_steps_per_s": n * nb * block / t, "steps": nb * block, "wall_s": t,
            "compile_and_warmup_s": t_compile + t_compile2, "force_ms": 1e3 * t_force,
            "rebuild_ms": 1e3 * t_rebuild, "neighbor_capacity": int(nbrs1.idx.shape[1]),
            "dt": dt, "box": L, "kinetic_energy_end": ke, "backend": used,
            "neighbor_builder": nfn.builder}


def _lmp_exe():
    exe = shutil.which("lmp") or shutil.which("lmp_serial") or shutil.which("lmp_mpi")
    return exe


def run_lammps(n, steps, exe, warm=100):
    """Time the same scene, from the same initial state, in LAMMPS (one MPI rank, one thread).

    Args:
        n: number of spheres.
        steps: timed steps.
        exe: path of the LAMMPS executable (``lmp``).
        warm: warm-up steps run before the timed ``run``.

    Returns:
        A dict with ``lammps_particle_steps_per_s``, ``lammps_wall_s`` (LAMMPS's own loop
        time of the timed run), ``lammps_procs`` and ``lammps_kinetic_energy_end``
        (None when the thermo output could not be read).

    Raises:
        RuntimeError: if LAMMPS exits with an error.
    """
    pos, vel, L = _initial(n)
    m, meff, c, dt = _params()
    gamma_n = c / meff
    with tempfile.TemporaryDirectory() as tdir:
        data = os.path.join(tdir, "init.data")
        with open(data, "w") as fh:
            fh.write("foulingjax bench dem initial state\n\n")
            fh.write(f"{n} atoms\n1 atom types\n\n")
            fh.write(f"0 {L:.17g} xlo xhi\n0 {L:.17g} ylo yhi\n0 {L:.17g} zlo zhi\n\nAtoms # sphere\n\n")
            for i, p in enumerate(pos):
                fh.write(f"{i + 1} 1 1.0 1.0 {p[0]:.17g} {p[1]:.17g} {p[2]:.17g}\n")
            fh.write("\nVelocities\n\n")
            for i, v in enumerate(vel):
                fh.write(f"{i + 1} {v[0]:.17g} {v[1]:.17g} {v[2]:.17g} 0 0 0\n")
        inp = os.path.join(tdir, "in.bench")
        with open(inp, "w") as fh:
            fh.write(f"""units lj
atom_style sphere
boundary p p p
comm_modify vel yes
read_data {data}
pair_style gran/hooke/history {KN!r} {2.0 / 7.0 * KN!r} {gamma_n!r} 0.0 {MU} 0
pair_coeff * *
neighbor {SKIN} bin
neigh_modify delay 0 every 1 check yes
fix 1 all nve/sphere
timestep {dt!r}
compute ke all ke
thermo_style custom step c_ke
thermo_modify format float %.10g norm no
thermo {steps}
run {warm}
run {steps}
""")
        env = dict(os.environ, OMP_NUM_THREADS="1")
        out = subprocess.run([exe, "-in", inp, "-log", "none"], capture_output=True, text=True,
                             cwd=tdir, env=env, timeout=3600)
        text = out.stdout
        if out.returncode != 0:
            raise RuntimeError(f"lmp failed ({out.returncode}): {(out.stdout + out.stderr)[-800:]}")
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", text)
    t, procs, nsteps, natoms = loops[-1]
    total = warm + steps
    ke = [float(m.group(1)) for m in re.finditer(rf"^\s*{total}\s+([0-9.eE+-]+)\s*$", text, re.M)]
    return {"lammps_particle_steps_per_s": int(natoms) * int(nsteps) / float(t),
            "lammps_wall_s": float(t), "lammps_procs": int(procs),
            "lammps_kinetic_energy_end": ke[-1] if ke else None}


def run_dem_bench(sizes=(1000, 10_000, 100_000), steps=1000, lammps=True, warm=100, block=20,
                  backend="auto", compare_xla=True):
    """One record per N (JSON contract: ``n``, ``particle_steps_per_s``,
    ``lammps_particle_steps_per_s``, ``ratio_vs_lammps``; plus the profile and the
    end kinetic energy of both codes, which agree for short runs: same scene, same
    initial state). ``steps`` and ``warm`` are rounded to whole blocks. ``backend``:
    the engine's pair kernel ("auto": the fused native kernel where it builds);
    ``compare_xla``: also time the pure-JAX (XLA) kernels in the same process
    (``xla_particle_steps_per_s``, ``native_speedup_vs_xla``)."""
    import jax

    from .. import dem

    exe = _lmp_exe() if lammps else None
    res = []
    for n in sizes:
        r = {"n": int(n)}
        s = steps if n <= 10_000 else max(block, steps // 5)
        s = block * max(1, s // block)
        w = block * max(1, warm // block)
        r.update(run_jax(n, s, block, w, backend))
        if compare_xla and r["backend"] != "xla":
            x = run_jax(n, s, block, w, "xla")
            r["xla_particle_steps_per_s"] = x["particle_steps_per_s"]
            r["xla_force_ms"], r["xla_rebuild_ms"] = x["force_ms"], x["rebuild_ms"]
            r["native_speedup_vs_xla"] = r["particle_steps_per_s"] / x["particle_steps_per_s"]
            r["xla_kinetic_energy_end"] = x["kinetic_energy_end"]
        if exe:
            r.update(run_lammps(n, s, exe, w))
            r["ratio_vs_lammps"] = r["particle_steps_per_s"] / r["lammps_particle_steps_per_s"]
        else:
            r["lammps_particle_steps_per_s"] = None
            r["ratio_vs_lammps"] = None
        res.append(r)
    dev = jax.devices()[0]
    return {"machine": f"{platform.machine()} {platform.processor() or ''} {dev.platform} "
                       f"({os.cpu_count()} cores) {getattr(dev, 'device_kind', '')}".strip(),
            "lammps": exe, "dtype": "float32", "native": dem.native.status() if backend != "xla" else None,
            "threads": {"jax_native_kernels": 1, "lammps_mpi_ranks": 1},
            "scene": {"packing_fraction": PHI, "k_n": KN, "restitution": E_REST, "friction": MU,
                      "skin": SKIN, "dt_over_contact_time": 1 / 20},
            "results": res}
