"""Complex elementary functions written for XLA's CPU back end.

XLA's CPU complex square root is many times slower than the algebraic formula below (the
parametric solver takes five per frequency; benchmarks/parametric.py and CHANGELOG.md give the
numbers).  The formula is the usual one of C99 ``csqrt``: no
cancellation (``|x|`` and ``|z|`` are added), the real part by a real square root, the other
part by one division, so it is accurate to a few units in the last place.

Differentiated by its own rule, ``d sqrt(z) = dz / (2 sqrt(z))`` (the root is holomorphic off
the branch cut, and on it the formula takes one side, whose derivative this is), not through
the formula: its absolute values, branches and parts would put a dozen real operations per
root into every reverse pass (the batched gradient of benchmarks/gradient.py compiles and runs
faster with the rule; the numbers are in benchmarks/results/gradient.json).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["sqrt"]


@jax.custom_jvp
def sqrt(z):
    """Principal square root of complex ``z``: ``Re >= 0``, and the imaginary part takes the
    sign of ``Im z`` (signed zeros included, as NumPy's), so ``sqrt(-1 - 0j) = -1j``.

    ``t = sqrt((|x| + |z|) / 2)``; for ``x >= 0`` the root is ``t + i y / (2 t)``, otherwise
    ``|y| / (2 t) + i copysign(t, y)``.  Differentiable everywhere except at ``z = 0`` (where
    the derivative is infinite), by the rule ``dz / (2 sqrt(z))`` (module docstring).
    """
    z = jnp.asarray(z)
    x, y = jnp.real(z), jnp.imag(z)
    t = jnp.sqrt(0.5 * (jnp.abs(x) + jnp.abs(z)))
    zero = t == 0.0
    other = jnp.where(zero, 0.0, 0.5 * y / jnp.where(zero, 1.0, t))
    right = x >= 0.0
    return jax.lax.complex(jnp.where(right, t, jnp.abs(other)), jnp.where(right, other, jnp.copysign(t, y)))


@sqrt.defjvp
def _sqrt_jvp(primals, tangents):
    """The tangent of the principal root, ``dz / (2 sqrt(z))``: one complex division."""
    (z,), (dz,) = primals, tangents
    root = sqrt(z)
    return root, dz / (2.0 * root)
