"""Evaluating a scalar kernel over many points in bounded memory: ``jax.lax.map`` in batches.

The modulation kernels hold per-harmonic intermediates (65 harmonics, each a 4x4 Floquet
system); a plain ``vmap`` over 2000 frequencies needs gigabytes.  :func:`batched` maps over
the broadcast elements in batches of :data:`BATCH`, vectorised within a batch.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["BATCH", "batched"]

#: Evaluations per step of the batched map (bounds the memory of the per-harmonic intermediates).
BATCH = 64


def batched(fn, *args):
    """``fn(*a)`` for every broadcast element ``a`` of ``args``; outputs (any pytree) get the
    broadcast shape as leading axes.

    The elements are padded (with copies of the last one) to whole batches, so that XLA compiles
    ``fn`` once; ``jax.lax.map(..., batch_size=)`` would compile it a second time for the
    remainder.
    """
    args = jnp.broadcast_arrays(*[jnp.asarray(a) for a in args])
    shape = args[0].shape
    flat = tuple(a.ravel() for a in args)
    size = flat[0].shape[0]
    one = jax.vmap(lambda *a: fn(*a))
    if size <= BATCH:
        out = one(*flat)
    else:
        steps = -(-size // BATCH)
        pad = steps * BATCH - size
        grid = tuple(jnp.pad(a, (0, pad), mode="edge").reshape(steps, BATCH) for a in flat)
        out = jax.lax.map(lambda a: one(*a), grid)
        out = jax.tree_util.tree_map(lambda o: o.reshape((steps * BATCH,) + o.shape[2:])[:size], out)
    return jax.tree_util.tree_map(lambda o: o.reshape(shape + o.shape[1:]), out)
