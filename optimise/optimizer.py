"""The optax loop: projected Adam in the scaled log-space, several starts in parallel.

``init``/``update`` are jitted once (a test asserts no retracing); each step updates all
starts together with ``vmap``.  Convergence: the best penalised objective over all starts has
changed by less than ``tol_db`` over the last ``patience`` steps (or ``max_steps`` is reached).
The recommendation is the best *feasible* design seen at any step (static deflection within
the limit); the baseline is the first start, so a feasible baseline is never beaten by a worse
recommendation.  If no feasible design is seen, ValueError.
"""

from __future__ import annotations

import math
import time
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .problem import DesignProblem

__all__ = ["OptimiserResult", "optimise", "make_step", "TRACE_COUNT"]

#: Number of times the optimiser step has been traced (tests assert it stays at one per problem).
TRACE_COUNT = {"step": 0}


class OptimiserResult(NamedTuple):
    u: np.ndarray  # best feasible design, scaled
    sensitivities_db_per_doubling: dict  # at u, from the compiled step's gradient
    objective_db: float  # its aggregated level (optimiser's harmonics)
    history_db: np.ndarray  # best penalised objective per step
    steps: int
    converged: bool
    evaluations: int  # model evaluations (design x speed), gradients counted as one each
    starts: int
    first_step_s: float  # compile + first step
    mean_step_s: float  # later steps


def make_step(problem: DesignProblem, learning_rate: float):
    """(init, step) for projected Adam on the penalised objective, vmapped over starts."""
    # Step size decays 3 % per step (0.05 -> 0.002 over 100 steps): large moves first, then a
    # settled optimum instead of Adam's oscillation around it.
    tx = optax.adam(optax.exponential_decay(learning_rate, transition_steps=1, decay_rate=0.97, end_value=1e-3))
    value_and_grad = jax.value_and_grad(problem.penalised)

    def init(u):
        return jax.vmap(tx.init)(u)

    def step(u, state):
        TRACE_COUNT["step"] += 1  # runs at trace time only
        values, grads = jax.vmap(value_and_grad)(u)
        feasible = jax.vmap(lambda ui: problem.deflection_ratio(problem.to_track(ui)) <= 1.0)(u)
        updates, state = jax.vmap(tx.update)(grads, state, u)
        new_u = jnp.clip(optax.apply_updates(u, updates), 0.0, 1.0)  # projection onto the bounds
        return new_u, state, values, feasible, grads

    return jax.jit(init), jax.jit(step)


def _starts(problem: DesignProblem, n_starts: int, seed: int) -> np.ndarray:
    base = np.clip(problem.to_u(problem.base), 0.0, 1.0)
    rng = np.random.default_rng(seed)
    n_var = base.size
    # Baseline, then a Latin hypercube over [0, 1]^V.
    lhs = (rng.permuted(np.tile(np.arange(n_starts - 1), (n_var, 1)), axis=1).T + rng.random((n_starts - 1, n_var))) / max(n_starts - 1, 1)
    return np.vstack([base[None, :], lhs]) if n_starts > 1 else base[None, :]


def optimise(
    problem: DesignProblem,
    *,
    n_starts: int = 4,
    max_steps: int = 150,
    learning_rate: float = 0.05,
    tol_db: float = 0.01,
    patience: int = 15,
    seed: int = 0,
    progress: Callable[[int, float], None] | None = None,
) -> OptimiserResult:
    """Minimise the problem's penalised objective; returns the best feasible design."""
    if n_starts < 1 or max_steps < 1:
        raise ValueError("n_starts and max_steps must be >= 1")
    init, step = make_step(problem, learning_rate)
    u = jnp.asarray(_starts(problem, n_starts, seed))
    state = init(u)
    base_u = np.clip(problem.to_u(problem.base), 0.0, 1.0)
    best_u, best_val = None, math.inf
    history = []
    converged = False
    n = 0
    timings = []
    for n in range(1, max_steps + 1):
        u_prev = np.asarray(u)
        t0 = time.perf_counter()
        u, state, values, feasible, _ = step(u, state)
        values, feasible = np.asarray(values), np.asarray(feasible)
        timings.append(time.perf_counter() - t0)
        # values/feasible belong to u_prev (evaluated before the update).
        for i in np.flatnonzero(feasible):
            if values[i] < best_val:
                best_val, best_u = float(values[i]), u_prev[i].copy()
        history.append(float(np.min(values)))
        if progress is not None:
            progress(n, history[-1])
        if n > patience and abs(history[-1 - patience] - history[-1]) < tol_db:
            converged = True
            break
    if best_u is None:
        raise ValueError(
            "no design within the bounds meets the static deflection limit "
            f"({problem.max_deflection * 1e3:g} mm): raise --max-deflection or widen the stiffness bounds"
        )
    evaluations = n * n_starts * problem.speeds.size
    # Sensitivities at the recommendation from the same compiled step (its gradient is the
    # objective's where the design is feasible: the penalty and its slope vanish there).
    rep = jnp.asarray(np.repeat(np.asarray(best_u)[None, :], n_starts, axis=0))
    grads = np.asarray(step(rep, init(rep))[4][0])
    span = np.log(problem.upper) - np.log(problem.lower)
    sens = {name: float(np.log(2.0) * g / w) for name, g, w in zip(problem.variables, grads, span)}
    return OptimiserResult(
        u=np.asarray(best_u),
        sensitivities_db_per_doubling=sens,
        objective_db=best_val,
        history_db=np.array(history),
        steps=n,
        converged=converged,
        evaluations=evaluations,
        starts=n_starts,
        first_step_s=timings[0],
        mean_step_s=float(np.mean(timings[1:])) if len(timings) > 1 else 0.0,
    )
