"""Fourier coefficients of the point receptance through a sleeper bay.

    a_n(w) = (1/l) int_0^l G_w(x|x) exp(+i k_n x) dx,   k_n = 2 pi n / l
           = (2/l) int_0^{l/2} G_w(x|x) cos(k_n x) dx    (bay symmetry G(x|x) = G(l-x|l-x))

(Nordborg, eqs. 4-7, low-velocity limit).  ``G_w(x|x)`` is an entire function of
``x`` inside the bay (a bilinear form in Krylov functions), so Gauss-Legendre
quadrature on the half bay converges geometrically; the default node count is
chosen from the measured convergence (tests/test_coefficients.py).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from . import _green
from ._checks import check_inputs

__all__ = ["receptance_coefficients", "default_nodes"]


def default_nodes(n_max: int) -> int:
    """Gauss-Legendre nodes on the half bay for harmonics up to ``n_max``.

    Measured (tests/test_coefficients.py): on Table 1 up to 2.5 kHz, 12 nodes give
    ``a_0..a_6`` to 1e-14 of ``|a_0|``, and ``a_0..a_10`` need 22 nodes (2e-15; 18 nodes:
    5e-10); the default is ``12 + n_max``.
    """
    return 12 + int(n_max)


@functools.lru_cache(maxsize=None)
def _gauss_legendre(n_nodes: int):
    nodes, weights = np.polynomial.legendre.leggauss(n_nodes)
    assert np.isclose(weights.sum(), 2.0, rtol=1e-14, atol=0)
    return 0.5 * (nodes + 1.0), 0.5 * weights  # on [0, 1]


def _coefficients_scalar(track, omega, n_max: int, n_nodes: int):
    half = 0.5 * track.sleeper_spacing
    u, wts = _gauss_legendre(n_nodes)
    x = half * u
    ops = _green.bay_operators(track, omega)
    alpha = jax.vmap(lambda xi: _green.point_receptance_scalar(ops, xi))(x)
    n = np.arange(-n_max, n_max + 1)
    cos = jnp.cos(2.0 * np.pi * n[:, None] * u[None, :] * 0.5)  # k_n x = pi n u
    return (cos * wts[None, :]) @ alpha  # (2/l) * half * sum w alpha cos = sum w alpha cos


@functools.partial(jax.jit, static_argnames=("n_max", "n_nodes"))
def _coefficients(track, omega, n_max, n_nodes):
    fn = functools.partial(_coefficients_scalar, track, n_max=n_max, n_nodes=n_nodes)
    return jnp.vectorize(fn, signature="()->(n)")(omega)


def receptance_coefficients(track, omega, n_max: int, n_nodes: int | None = None):
    """Fourier coefficients ``a_{-n_max..n_max}(omega)`` of the point receptance [m/N].

    ``G_w(x|x) = sum_n a_n exp(-i k_n x)`` (Nordborg eq. 4, low-velocity limit),
    ``a_n = a_{-n}``.  Index ``n_max + n`` holds ``a_n``.

    Args:
        track: the track.
        omega: angular frequency [rad/s], any shape.
        n_max: highest harmonic (static int >= 0).
        n_nodes: Gauss-Legendre nodes on the half bay (static); default
            :func:`default_nodes`.

    Returns:
        complex128 array of shape ``omega.shape + (2 n_max + 1,)`` [m/N].

    Example:
        >>> import jax; jax.config.update("jax_enable_x64", True)
        >>> from railvib_jax import receptance_coefficients, tracks
        >>> a = receptance_coefficients(tracks.table1(), 0.0, n_max=1)
        >>> round(float(a[2].real) * 1e12, 2)  # a_1(0) [1e-12 m/N]; the paper: about -82.5
        -82.42
    """
    if not isinstance(n_max, (int, np.integer)) or isinstance(n_max, bool) or n_max < 0:
        raise ValueError(f"receptance_coefficients: n_max={n_max!r} must be an integer >= 0")
    if n_nodes is None:
        n_nodes = default_nodes(int(n_max))
    if not isinstance(n_nodes, (int, np.integer)) or isinstance(n_nodes, bool) or n_nodes < 1:
        raise ValueError(f"receptance_coefficients: n_nodes={n_nodes!r} must be an integer >= 1")
    check_inputs("receptance_coefficients", track, omega)
    return _coefficients(track, omega, int(n_max), int(n_nodes))
