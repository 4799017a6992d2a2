"""Complex elementary functions written for XLA's CPU back end.

XLA's complex square root costs about 116 ns per element on a 2-core x86-64 CPU, against 4.3 ns
for the algebraic formula below and 11 ns for a complex exponential (measured with jaxlib
0.10.2; ``benchmarks/parametric.py`` quotes the effect on the parametric solver, which takes
five square roots per frequency).  The formula is the usual one of C99 ``csqrt``: no
cancellation (``|x|`` and ``|z|`` are added), the real part by a real square root, the other
part by one division, so it is accurate to a few units in the last place.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["sqrt"]


def sqrt(z):
    """Principal square root of complex ``z``: ``Re >= 0``, and the imaginary part takes the
    sign of ``Im z`` (signed zeros included, as NumPy's), so ``sqrt(-1 - 0j) = -1j``.

    ``t = sqrt((|x| + |z|) / 2)``; for ``x >= 0`` the root is ``t + i y / (2 t)``, otherwise
    ``|y| / (2 t) + i copysign(t, y)``.  Differentiable everywhere except at ``z = 0`` (where
    the derivative is infinite), with no NaN from the guarded branch.
    """
    z = jnp.asarray(z)
    x, y = jnp.real(z), jnp.imag(z)
    t = jnp.sqrt(0.5 * (jnp.abs(x) + jnp.abs(z)))
    zero = t == 0.0
    other = jnp.where(zero, 0.0, 0.5 * y / jnp.where(zero, 1.0, t))
    right = x >= 0.0
    return jax.lax.complex(jnp.where(right, t, jnp.abs(other)), jnp.where(right, other, jnp.copysign(t, y)))
