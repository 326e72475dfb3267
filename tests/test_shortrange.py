import jax
import jax.numpy as jnp
import numpy as np

from foulingjax.interactions import shortrange as S

R, A = 0.4e-6, 1e-20


def test_nonoverlap_force_is_minus_dU_dh_and_as_printed():
    f0, rc = 2e-12, 0.01
    h = jnp.geomspace(1e-11, 5e-8, 30)
    du = jax.vmap(jax.grad(S.nonoverlap_energy), (0, None, None, None))(h, R, f0, rc)
    np.testing.assert_allclose(S.nonoverlap_force(h, R, f0, rc), -du, rtol=1e-9)
    z = h / R
    printed = f0 * np.exp(-z / rc) / (1 - np.exp(-z / rc))  # Agbangla et al. (2014) eq 14
    np.testing.assert_allclose(S.nonoverlap_force(h, R, f0, rc), printed, rtol=1e-10)
    # diverges like F0 r_c / z at contact
    np.testing.assert_allclose(S.nonoverlap_force(1e-11, R, f0, rc) * (1e-11 / R) / rc, f0, rtol=2e-3)


def test_born_limits_and_consistency():
    h = jnp.array([0.2e-9, 0.5e-9, 1e-9])
    sigma = S.BORN_SIGMA
    # Derjaguin limit of the sphere-plate form
    np.testing.assert_allclose(S.born_sphere_plate(h, R, A), A * sigma**6 * R / (1260 * h**7), rtol=1e-3)
    # sphere-sphere -> sphere-plate with R2 -> inf
    np.testing.assert_allclose(S.born_sphere_sphere(h, R, 1e6 * R, A), S.born_sphere_plate(h, R, A), rtol=1e-3)
    # repulsive and steep: energy ratio over a factor 2 in h is 2^7
    np.testing.assert_allclose(S.born_sphere_sphere(0.2e-9, R, R, A) / S.born_sphere_sphere(0.4e-9, R, R, A),
                               2.0**7, rtol=1e-12)
