"""Registering frozen dataclasses as pytrees whose unflattening bypasses ``__init__``.

Validation lives in ``__post_init__`` and runs when users construct or ``replace`` a
parameter set; JAX rebuilds trees with tracers, cotangents, ``None`` or sentinels, which must
never meet it (equinox does the same).
"""

from __future__ import annotations

import jax

__all__ = ["register_bypassing_init"]


def register_bypassing_init(cls, data_fields, meta_fields):
    """Register ``cls``: ``data_fields`` are leaves, ``meta_fields`` static auxiliary data."""
    data_fields, meta_fields = tuple(data_fields), tuple(meta_fields)

    def flatten_with_keys(obj):
        children = tuple((jax.tree_util.GetAttrKey(n), getattr(obj, n)) for n in data_fields)
        return children, tuple(getattr(obj, n) for n in meta_fields)

    def flatten(obj):
        return tuple(getattr(obj, n) for n in data_fields), tuple(getattr(obj, n) for n in meta_fields)

    def unflatten(aux, children):
        obj = object.__new__(cls)
        for name, value in zip(data_fields, children):
            object.__setattr__(obj, name, value)
        for name, value in zip(meta_fields, aux):
            object.__setattr__(obj, name, value)
        return obj

    jax.tree_util.register_pytree_with_keys(cls, flatten_with_keys, unflatten, flatten)
    return cls
