"""Gauss-Legendre rules on [0, 1]: the one home of the quadrature nodes and weights.

``gauss_legendre(n)`` integrates polynomials of degree ``2n - 1`` on [0, 1] exactly;
``composite_rule(n_panels, n_nodes)`` repeats it on ``n_panels`` equal panels, for integrands
that are smooth but peaked (the contact force inside a bay near the pinned-pinned frequency,
the rail ESD within a band).  Both are float64 NumPy arrays, cached and read-only, and checked
when they are made (diffrax's ``ButcherTableau.__post_init__`` does the same): weights positive
and summing to 1, nodes increasing inside (0, 1), the rule exact for ``u^(2n-1)`` to rounding.
"""

from __future__ import annotations

import functools

import numpy as np

from ._checks import InputError

__all__ = ["gauss_legendre", "composite_rule", "MAX_NODES", "MAX_PANELS"]

#: Largest Gauss-Legendre rule accepted.
MAX_NODES = 4096
#: Largest number of panels of a composite rule.
MAX_PANELS = 1 << 16


def _check_count(name, value, high):
    if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)) or not 1 <= value <= high:
        raise InputError("quadrature", name, f"{value!r} must be an integer in [1, {high}]", separator="=")
    return int(value)


def _frozen(*arrays):
    for a in arrays:
        a.setflags(write=False)
    return arrays


@functools.cache
def gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(nodes, weights)`` of the ``n``-point Gauss-Legendre rule on [0, 1], float64.

    ``sum(w * f(u))`` approximates ``int_0^1 f(u) du``, exactly for polynomials of degree up to
    ``2n - 1``.

    Example:
        >>> u, w = gauss_legendre(3)
        >>> round(float(w @ u**5), 15)  # int_0^1 u^5 du = 1/6
        0.166666666666667
    """
    n = _check_count("n", n, MAX_NODES)
    x, w = np.polynomial.legendre.leggauss(n)
    nodes, weights = 0.5 * (x + 1.0), 0.5 * w
    degree = 2 * n - 1
    exact = 1.0 / (degree + 1)
    if not (
        np.all(weights > 0)
        and np.all(np.diff(nodes) > 0)
        and 0.0 < nodes[0]
        and nodes[-1] < 1.0
        and abs(weights.sum() - 1.0) <= 1e-13
        # Nodes carry errors of order n unit roundoffs and u^d amplifies them d times
        # (measured: below 0.3 n d eps for every n <= 1024).
        and abs(weights @ nodes**degree - exact) <= n * degree * np.finfo(np.float64).eps * exact
    ):
        raise AssertionError(f"quadrature: the {n}-point Gauss-Legendre rule failed its checks")
    return _frozen(nodes, weights)


@functools.cache
def composite_rule(n_panels: int, n_nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """``(nodes, weights)`` on [0, 1]: ``n_panels`` equal panels of ``n_nodes`` Gauss-Legendre
    points each (``n_panels * n_nodes`` points in increasing order, float64).

    Example:
        >>> u, w = composite_rule(4, 2)
        >>> u.size, round(float(w @ u**3), 15)  # int_0^1 u^3 du = 1/4
        (8, 0.25)
    """
    n_panels = _check_count("n_panels", n_panels, MAX_PANELS)
    u, w = gauss_legendre(n_nodes)
    nodes = (np.arange(n_panels)[:, None] + u[None, :]).ravel() / n_panels
    weights = np.tile(w, n_panels) / n_panels
    if not (np.all(np.diff(nodes) > 0) and abs(weights.sum() - 1.0) <= 1e-13):
        raise AssertionError(f"quadrature: the composite rule ({n_panels} x {n_nodes}) failed its checks")
    return _frozen(nodes, weights)
