"""One rest-to-rest motion timed directly on the 12 ms output grid (CasADi + IPOPT).

Why the grid formulation (issue 10). The controller runs, and ``check_limits`` judges, the
finite differences of the 12 ms records. Here the variables *are* those records: the arc length
``s_k`` reached at each output sample ``k`` of the motion, so the posture written to the EMI is
``q_k = Q(s_k)`` and the constraint rows are the very differences the check computes::

    |Δ¹q_k| ≤ c·h,  |Δ²q_k| ≤ b·h²,  |Δ³q_k| ≤ k·h³      (records padded with 3 rest samples
                                                          at both ends, as the check pads them)
    s_0 = 0, s_k = L for k ≥ n (rest after), s_{k+1} ≥ s_k (never backwards on the path)
    minimise  Σ_j w_j Σ_k (Δ²q_{j,k} / h²)² · h          (DESIGN.md's acceleration cost)

A limit that holds in the solver therefore holds on the file, up to the solver's tolerance and the
EMI's 6 decimals, both of which are covered by a margin on the bounds (``_bound``). Nothing is
interpolated after the solve, so there is no gap between a knot model and the output, and no
retry loop. The continuous route (bounding the trajectory between knots) would need bounds on a
spline composed with a spline; the grid route needs none.

The path ``Q`` of a motion is a cubic spline over arc length through the recorded postures
(Douglas–Peucker-thinned at ``THIN_DEG``); a straight PTP move is one linear piece, which makes
the problem a convex QP solved in a few iterations. Each output sample uses the polynomial of one
piece, chosen from the starting guess, and may run past that piece's ends only as far as the
piece's cubic stays within ``REACH_DEG`` of its neighbour's (``MotionPath.reach``); where a
solution presses against that reach, the pieces are re-chosen and the motion solved again (warm).
The written posture is always the polynomial the solver used, so the limits hold exactly and the
path is kept to ``THIN_DEG + REACH_DEG``.

Motions are independent: between two motions the robot holds its posture for at least
``MIN_GAP_STEPS`` records, so that no difference window spans two motions (the caller's duty,
``timing.py``). Solvers are built once per sample-count bucket and reused for every motion,
robot and cell (the path enters as parameters).
"""

from __future__ import annotations

import hashlib
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from cellplan.trajectory import H_S, Array, Limits

THIN_DEG = 0.01
REACH_DEG = 0.005
PAD = 3
MIN_GAP_STEPS = 2
"""Rest records between two motions: with two, every jerk window lies within one padded motion."""
ROUND_DEG = 5e-7
"""Half the last digit the EMI writer prints (6 decimals)."""
REL_MARGIN = 1e-5
_BUCKET_RATIO = 1.15


@dataclass(frozen=True)
class MotionPath:
    """A motion's path: pieces ``i`` on arc ``[breaks[i], breaks[i+1]]`` with posture
    ``c0 + c1·u + c2·u² + c3·u³`` at ``u = s − breaks[i]`` (``coef[i]`` is 4 × joints)."""

    breaks: Array
    coef: Array
    reach: Array

    @property
    def length(self) -> float:
        return float(self.breaks[-1])

    @property
    def start(self) -> Array:
        return np.asarray(self.coef[0, 0], dtype=float)

    @property
    def end(self) -> Array:
        out: Array = self.at(np.array([self.length]), np.array([len(self.coef) - 1]))[0]
        return out

    def piece_of(self, s: Array) -> Array:
        idx = np.searchsorted(self.breaks, s, side="right") - 1
        return np.clip(idx, 0, len(self.coef) - 1)

    def at(self, s: Array, piece: Array) -> Array:
        u = (np.asarray(s, dtype=float) - self.breaks[piece])[:, None]
        c = self.coef[piece]
        return np.asarray(c[:, 0] + u * (c[:, 1] + u * (c[:, 2] + u * c[:, 3])), dtype=float)

    def key(self) -> bytes:
        h = hashlib.blake2b(digest_size=16)
        h.update(np.ascontiguousarray(self.breaks).tobytes())
        h.update(np.ascontiguousarray(self.coef).tobytes())
        return h.digest()


def motion_path(postures_deg: Array) -> MotionPath:
    """The path through a motion's recorded postures (repeated postures merged)."""
    q = np.asarray(postures_deg, dtype=float)
    step = np.linalg.norm(np.diff(q, axis=0), axis=1)
    q = q[np.concatenate([[True], step > 1e-9])]
    if len(q) < 2:
        raise ValueError("a motion must move")
    chord = q[-1] - q[0]
    length = float(np.linalg.norm(chord))
    mid = q[1:-1] - q[0]
    if length > 0 and len(mid):
        t = np.clip(mid @ chord / length**2, 0.0, 1.0)
        off = np.linalg.norm(mid - t[:, None] * chord, axis=1).max()
    else:
        off = 0.0
    if length > 0 and off <= THIN_DEG:
        coef = np.zeros((1, 4, q.shape[1]))
        coef[0, 0] = q[0]
        coef[0, 1] = chord / length
        return MotionPath(np.array([0.0, length]), coef, np.array([np.inf]))
    q = _thin(q, THIN_DEG)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    if len(q) == 2:
        coef = np.zeros((1, 4, q.shape[1]))
        coef[0, 0] = q[0]
        coef[0, 1] = (q[1] - q[0]) / arc[-1]
        return MotionPath(arc, coef, np.array([np.inf]))
    spline = CubicSpline(arc, q, axis=0, bc_type="not-a-knot")
    c = np.asarray(spline.c)  # (4, pieces, joints), highest power first
    coef = np.transpose(c[::-1], (1, 0, 2)).copy()
    jump = np.abs(np.diff(coef[:, 3, :], axis=0)).max(axis=1)  # cubic difference at each break
    with np.errstate(divide="ignore"):
        r = np.cbrt(REACH_DEG / np.maximum(jump, 1e-300))
    seg = np.diff(arc)
    reach = np.minimum(np.concatenate([r, [np.inf]]), np.concatenate([[np.inf], r]))
    # never further than the neighbouring pieces themselves
    nb = np.minimum(np.concatenate([[np.inf], seg[:-1]]), np.concatenate([seg[1:], [np.inf]]))
    return MotionPath(arc, coef, np.minimum(reach, nb))


def _thin(q: Array, tol: float) -> Array:
    """Douglas–Peucker: the postures needed to stay within ``tol`` of the polyline."""
    keep = np.zeros(len(q), dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, len(q) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        ch = q[b] - q[a]
        l2 = float(ch @ ch)
        mid = q[a + 1 : b] - q[a]
        t = np.clip(mid @ ch / l2, 0.0, 1.0) if l2 > 0 else np.zeros(len(mid))
        d = np.linalg.norm(mid - t[:, None] * ch, axis=1)
        k = int(np.argmax(d))
        if d[k] > tol:
            keep[a + 1 + k] = True
            stack += [(a, a + 1 + k), (a + 1 + k, b)]
    return q[keep]


@dataclass(frozen=True)
class GridSolution:
    """``s`` and ``postures`` at samples ``0..n`` of the motion (``n`` steps of 12 ms)."""

    ok: bool
    s: Array
    postures: Array
    cost: float
    message: str
    iterations: int = 0
    solve_s: float = 0.0


@dataclass
class _Solver:
    fn: Any
    n_samples: int


_SOLVERS: OrderedDict[tuple[int, int, str], _Solver] = OrderedDict()
_SOLVER_CACHE = 24


def bucket(n: int) -> int:
    """The smallest solver size ≥ ``n`` steps (geometric buckets, so few solvers are built)."""
    b = 8
    while b < n:
        b = max(b + 1, int(np.ceil(b * _BUCKET_RATIO)))
    return b


def _solver(n: int, joints: int, kind: str) -> _Solver:
    key = (n, joints, kind)
    hit = _SOLVERS.get(key)
    if hit is not None:
        _SOLVERS.move_to_end(key)
        return hit
    import casadi as ca

    m = n + 1  # samples 0..n
    s = ca.SX.sym("s", m)
    origin = ca.SX.sym("o", m)
    coef = ca.SX.sym("c", 4 * joints, m)
    ends = ca.SX.sym("e", joints, 2)
    w = ca.SX.sym("w", joints)
    fscale = ca.SX.sym("f")
    u = ca.repmat((s - origin).T, joints, 1)
    c0, c1, c2, c3 = (coef[i * joints : (i + 1) * joints, :] for i in range(4))
    q = c0 + u * (c1 + u * (c2 + u * c3))
    padded = ca.horzcat(ca.repmat(ends[:, 0], 1, PAD), q, ca.repmat(ends[:, 1], 1, PAD))
    d1 = padded[:, 1:] - padded[:, :-1]
    d2 = d1[:, 1:] - d1[:, :-1]
    d3 = d2[:, 1:] - d2[:, :-1]
    if kind == "cost":
        f = fscale * ca.sum1(ca.sum2(d2**2) * w) / H_S**3
    else:  # "fastest": be as far along the path as possible at every sample
        f = -fscale * ca.sum1(s)
    g = ca.vertcat(ca.vec(d1), ca.vec(d2), ca.vec(d3), s[1:] - s[:-1])
    p = ca.vertcat(origin, ca.vec(coef), ca.vec(ends), w, fscale)
    opts: dict[str, Any] = {
        "print_time": False,
        "ipopt": {
            "print_level": 0,
            "sb": "yes",
            "tol": 1e-9,
            "constr_viol_tol": 1e-10,
            "acceptable_tol": 1e-7,
            "acceptable_constr_viol_tol": 1e-10,
            "max_iter": 400,
            "mu_strategy": "adaptive",
            "linear_solver": "mumps",
        },
    }
    fn = ca.nlpsol(f"grid_{kind}_{n}", "ipopt", {"x": s, "p": p, "f": f, "g": g}, opts)
    out = _Solver(fn, m)
    _SOLVERS[key] = out
    while len(_SOLVERS) > _SOLVER_CACHE:
        _SOLVERS.popitem(last=False)
    return out


def _bound(limit: Array, order: int) -> Array:
    """The row bound for a limit on the ``order``-th difference: the limit less a relative
    margin for the solver's tolerance and an absolute one for the EMI's rounding (each record
    off by ≤ ROUND_DEG moves a k-th difference by ≤ 2^k·ROUND_DEG)."""
    out: Array = np.maximum(limit * H_S**order * (1 - REL_MARGIN) - 2**order * ROUND_DEG, 0.0)
    return out


def solve_motion(
    path: MotionPath,
    n: int,
    limits: Limits,
    weights: Array,
    *,
    guess: Array | None = None,
    fastest: bool = False,
    lower: Array | None = None,
    upper: Array | None = None,
    max_rounds: int = 8,
) -> GridSolution:
    """Time ``path`` over ``n`` steps (rest before and after).

    ``fastest``: instead of the cost, be as far along as possible at every sample (the caller
    reads the first sample at the end as the motion's shortest time). ``lower``/``upper``: per
    sample bounds on ``s`` (zone events). ``guess``: a starting ``s`` of ``n + 1`` samples.
    """
    t0 = time.perf_counter()
    L = path.length
    J = path.coef.shape[2]
    N = bucket(n)
    sol = _solver(N, J, "fastest" if fastest else "cost")
    m = N + 1
    if guess is None:
        tt = np.clip(np.arange(m) / max(n, 1), 0.0, 1.0)
        s0 = L * tt**3 * (10 - 15 * tt + 6 * tt**2)
    else:
        s0 = np.concatenate([guess, np.full(m - len(guess), L)])[:m]
    lo_user = np.zeros(m)
    hi_user = np.full(m, L)
    if lower is not None:
        lo_user[: len(lower)] = np.maximum(lo_user[: len(lower)], lower)
    if upper is not None:
        hi_user[: len(upper)] = np.minimum(hi_user[: len(upper)], upper)
    hi_user[0] = 0.0
    lo_user[n:] = L
    hi_user[n:] = L
    ends = np.stack([path.start, path.end], axis=1)
    rows = m + 2 * PAD
    lim_rows = []
    for order, lim in ((1, limits.velocity), (2, limits.acceleration), (3, limits.jerk)):
        lim_rows.append(np.tile(_bound(np.asarray(lim, dtype=float), order), rows - order))
    ub_lim = np.concatenate(lim_rows)
    lbg = np.concatenate([-ub_lim, np.zeros(m - 1)])
    ubg = np.concatenate([ub_lim, np.full(m - 1, np.inf)])
    fscale = 1.0 / max(L * m, 1e-9) if fastest else 1.0
    x = np.clip(s0, lo_user, hi_user)
    iterations = 0
    message = ""
    piece = path.piece_of(x)
    for _ in range(max_rounds):
        lo = np.maximum(lo_user, path.breaks[piece] - path.reach[piece])
        hi = np.minimum(hi_user, path.breaks[piece + 1] + path.reach[piece])
        lo = np.minimum(lo, hi)
        x = np.clip(x, lo, hi)
        origin = path.breaks[piece]
        coef = path.coef[piece].reshape(m, 4 * J).T  # rows c0(J) c1(J) c2(J) c3(J)
        if not fastest:
            d2 = np.diff(_padded(path, x, piece), n=2, axis=0)
            c_guess = float(np.sum(weights * d2**2)) / H_S**3
            fscale = 1.0 / c_guess if c_guess > 1e-12 else 1.0
        p = np.concatenate([origin, coef.ravel(order="F"), ends.ravel(order="F"),
                            np.asarray(weights, dtype=float), [fscale]])
        r = sol.fn(x0=x, p=p, lbx=lo, ubx=hi, lbg=lbg, ubg=ubg)
        stats = sol.fn.stats()
        iterations += int(stats.get("iter_count", 0))
        message = str(stats.get("return_status", ""))
        x = np.clip(np.asarray(r["x"]).ravel(), lo, hi)
        x = np.maximum.accumulate(x)
        solved = message in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        # pressed against a piece's reach (or stuck): choose pieces again from this point
        pressed = ((x <= lo + 1e-7) & (lo > lo_user + 1e-9)) | (
            (x >= hi - 1e-7) & (hi < hi_user - 1e-9))
        new_piece = path.piece_of(x)
        if (solved and not pressed.any()) or np.array_equal(new_piece, piece):
            break
        piece = new_piece
    ok = message in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    xs = x[: n + 1]
    postures = path.at(xs, piece[: n + 1])
    postures[0] = path.start
    if ok:
        ok = _holds(postures, limits)
        if not ok:
            message = "the solver's timing breaks a limit on the records"
    d2 = np.diff(_pad_records(postures), n=2, axis=0)
    cost = float(np.sum(weights * d2**2)) / H_S**3
    return GridSolution(ok, xs, postures, cost, message, iterations, time.perf_counter() - t0)


def _padded(path: MotionPath, s: Array, piece: Array) -> Array:
    return _pad_records(path.at(s, piece))


def _pad_records(q: Array) -> Array:
    first = np.repeat(q[:1], PAD, axis=0)
    last = np.repeat(q[-1:], PAD, axis=0)
    return np.asarray(np.vstack([first, q, last]), dtype=float)


def _holds(postures: Array, limits: Limits) -> bool:
    q = np.round(_pad_records(postures), 6)
    for order, lim in ((1, limits.velocity), (2, limits.acceleration), (3, limits.jerk)):
        d = np.diff(q, n=order, axis=0) / H_S**order
        if (np.abs(d) > np.asarray(lim) * (1 + 1e-9)).any():
            return False
    return True
