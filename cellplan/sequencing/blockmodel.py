"""A lower bound of the joint re-timing NLP itself, on the durations of its solver blocks.

The NLP (``cellplan.retime.nlp``) times each robot's cycle as *blocks* (``retime.blocks``): free
motions, each timed rest to rest, dwells and fixed motions. Its cost is a sum over free blocks,
each term depending only on that block's own variables; robots and blocks are coupled only
through durations: each robot within the cycle time, and zone events, which with bookings at
standstills (``options.segments``: ``standstills``, the default, or ``zone_events``) sit at block
boundaries. So for one zone order the joint NLP equals

    min Σ_b f_b(T_b)  over block durations T satisfying linear constraints,

where ``f_b(T)`` is the least NLP cost of block ``b`` alone in time ``T``. Two facts make ``f_b``
cheap to bound from below without solving the joint problem:

- slowing a feasible timing uniformly from ``T`` to ``T' > T`` keeps it feasible (velocity,
  acceleration and jerk shrink; the mesh ratio is unchanged) and scales its cost by
  ``(T/T')³``, so ``g(T) = f(T)·T³`` is non-increasing;
- hence on ``(T_i, T_{i+1}]`` between two sampled durations, ``f(T) ≥ g(T_{i+1}) / T³``.

``block_model`` samples ``f_b`` (a small single-block NLP per sample, on the executor, shared
between blocks of the same geometry), turns the bound above into lines below it
(``curve_lines``) and returns a ``milp.TimingModel`` over block durations. The order MILP on it
lists orders by a lower bound of their joint NLP cost (up to how well IPOPT solves each block:
the same trust the search already puts in every NLP score), far tighter than the convex
surrogate's, and the search can prove an order or state a small gap.

``None`` (the caller keeps the surrogate) for the energy objective, sequential mode, or a zone
event inside a free motion (``options.segments: none``).
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import math
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from cellplan.retime.blocks import Block, blocks_of, minimum_motion_time
from cellplan.retime.problem import CellProblem, RobotProblem, Status
from cellplan.sequencing.milp import Row, TimingModel
from cellplan.sources import CycleOperation
from cellplan.trajectory import H_S, Array
from cellplan.zones import ZoneVisit

SAMPLES = 4
"""Sampled durations per block between its least feasible time and 3x its recorded time (and
one more at the cycle time)."""
TANGENTS = 3
"""Tangent points per sampled interval."""
SAFETY = 1e-6
"""Relative margin under each sample (IPOPT's tolerance)."""
BLOCK_TIME_LIMIT_S = 10.0
FIRST_SAMPLE = 1.15
"""The shortest sampled duration, relative to the block's least motion time."""


@dataclass(frozen=True)
class RobotBlocks:
    """One robot's solver blocks as the joint NLP cuts them, and the model's duration column
    of each (``None``: a constant duration)."""

    robot: RobotProblem
    blocks: list[Block]
    cols: list[int | None]


@dataclass(frozen=True)
class BlockJob:
    """One block alone: its sub-problem and the durations to sample."""

    key: str
    robot: RobotProblem
    durations: tuple[float, ...]


def block_problem(rp: RobotProblem, b: Block) -> RobotProblem | None:
    """The robot's free block ``b`` as a one-motion robot, or ``None`` if its solver knots would
    differ from the block's in the cell (then its cost cannot be sampled alone)."""
    q = rp.positions_deg[b.start : b.stop + 1]
    op = CycleOperation("motion", 0, len(q) - 1, (len(q) - 1) * H_S)
    sub = RobotProblem(rp.robot_id, q, [op], rp.limits, rp.weights, rp.knot_stride)
    sb = blocks_of(sub, "full")
    if len(sb) != 1 or sb[0].kind != "free" or not np.array_equal(sb[0].knots, b.knots - b.start):
        return None
    return sub


class BlockSolver:
    """The NLP of one block alone, built once; each duration only changes the bound on the
    block's time (the last constraint row); every solve starts from the recorded timing
    scaled to its duration."""

    def __init__(self, robot: RobotProblem, top_s: float) -> None:
        from cellplan.retime import nlp

        self._nlp = nlp
        self.robot = robot
        cp = CellProblem([robot], float(top_s), [], "full", BLOCK_TIME_LIMIT_S)
        self.built = nlp._build(cp)
        self.top_s = float(top_s)
        if self.built.solver is not None:
            self.lbx, self.ubx, self.lbg, self.ubg = nlp._bounds(self.built, cp)
        self.solved: dict[float, np.ndarray] = {}  # duration -> solution
        self.n_solves = 0

    def cost(self, duration_s: float) -> float:
        """Least NLP cost of the block in ``duration_s`` (``inf`` if none was found)."""
        built = self.built
        if built.solver is None:
            return 0.0
        self.n_solves += 1
        # Start from the recorded timing scaled uniformly to this duration, as the joint NLP
        # starts (the variables are inverse step times). Starting from a neighbouring
        # duration's solution instead lands in other local optima, up to 1.6 % dearer.
        d = float(duration_s)
        x0 = np.clip(np.asarray(built.x0, dtype=float) * (self.top_s / d), self.lbx, self.ubx)
        ubg = [*self.ubg[:-1], d]
        sol = built.solver(x0=list(x0), lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=ubg)
        ret = str(built.solver.stats().get("return_status", ""))
        if self._nlp._status(ret) is not Status.OK:
            return math.inf
        self.solved[d] = np.array(sol["x"]).ravel()
        return float(sol["f"]) / built.scale


def _public_cost(robot: RobotProblem, duration_s: float) -> float:
    from cellplan.retime import solve

    res = solve(CellProblem([robot], float(duration_s), [], "full", BLOCK_TIME_LIMIT_S))
    return res.cost if res.ok and math.isfinite(res.cost) else math.inf


_SOLVERS: OrderedDict[str, BlockSolver] = OrderedDict()
_SOLVERS_SIZE = 512


def _solver(job: BlockJob) -> BlockSolver:
    """The block's solver, built once per process (blocks of one geometry share it)."""
    bs = _SOLVERS.get(job.key)
    if bs is None:
        bs = BlockSolver(job.robot, max(job.durations))
        _SOLVERS[job.key] = bs
        while len(_SOLVERS) > _SOLVERS_SIZE:
            _SOLVERS.popitem(last=False)
    else:
        _SOLVERS.move_to_end(job.key)
    return bs


Sample = tuple[float, Array | None]
"""One sampled duration's answer: the block's least cost there (``inf``: none found) and the
timing that costs it (the block's inverse step times ``u``, ``None`` when not known)."""


def tabulate_steps(job: BlockJob) -> list[Sample]:
    """Worker: the least NLP cost of the block alone in each of ``job.durations`` and its
    timing, longest first."""
    out: dict[float, Sample] = {}
    try:
        bs = _solver(job)
        for t in sorted(job.durations, reverse=True):
            c = bs.cost(t)
            out[t] = (c, bs.solved.get(float(t)) if math.isfinite(c) else None)
    except (AttributeError, TypeError, KeyError, IndexError):
        # The solver's internals moved: the public path, one build per duration.
        out = {t: (_public_cost(job.robot, t), None) for t in job.durations}
    return [out[t] for t in job.durations]


def tabulate_batch(jobs: Sequence[BlockJob]) -> list[list[Sample]]:
    """Worker: ``tabulate_steps`` of several blocks (one round trip for many small solves)."""
    return [tabulate_steps(job) for job in jobs]


def tabulate(job: BlockJob) -> list[float]:
    """Worker: the least NLP cost of the block alone in each of ``job.durations`` (``inf``
    where the solver found none)."""
    return [c for c, _ in tabulate_steps(job)]


def curve_lines(t_lo: float, t_hi: float, t: Array, cost: Array,
                per_interval: int = TANGENTS, points: Sequence[float] | None = None
                ) -> tuple[Array, Array]:
    """Lines ``alpha + beta·T`` below the block's cost on ``[t_lo, t_hi]``, from samples
    ``cost[i] = f(t[i])`` (``inf``: not solved, ignored).

    With ``ĝ_i = min_{k ≤ i} f(t_k)·t_k³`` (less ``SAFETY``) the piecewise bound
    ``ℓ(T) = ĝ_{i+1}/T³`` on ``(t_i, t_{i+1}]`` lies below ``f``; each line is a tangent of
    one piece, lowered by its largest excess over ``ℓ`` on the whole domain, so it lies below
    ``ℓ`` everywhere.
    ``points``: tangents there only (of the piece holding each), instead of ``per_interval``
    in every interval.
    """
    ok = np.isfinite(cost) & (t >= t_lo * (1 - 1e-12))
    ts, gs = t[ok], cost[ok] * t[ok] ** 3
    order = np.argsort(ts)
    ts, gs = ts[order], gs[order]
    if not len(ts) or t_hi <= t_lo:
        return np.zeros(0), np.zeros(0)
    # A computed cost is that of a timing found, never below the least: where a longer time
    # came out dearer than a shorter one, the shorter one's level is the truer one.
    ghat = np.minimum.accumulate(gs) * (1 - SAFETY)
    # Intervals [left_k, right_k] with ℓ = ghat_k / T³; the first starts at t_lo.
    left = np.concatenate([[t_lo], ts[:-1]])
    right = ts.copy()
    keep = left < t_hi
    left, right, ghat = left[keep], np.minimum(right[keep], t_hi), ghat[keep]
    if ts[-1] < t_hi:  # beyond the last sample nothing is known but f ≥ 0
        left = np.append(left, ts[-1])
        right = np.append(right, t_hi)
        ghat = np.append(ghat, 0.0)
    alphas, betas = [], []
    for k in range(len(left)):
        if ghat[k] <= 0:
            continue
        if points is None:
            where = np.geomspace(max(left[k], 1e-6), right[k], per_interval)
        else:
            where = np.array([p for p in points if left[k] < p <= right[k]
                              or (k == 0 and p <= right[k])])
        for p in where:
            a, b = 4.0 * ghat[k] / p**3, -3.0 * ghat[k] / p**4
            alphas.append(a - max(_excess(a, b, left, right, ghat), 0.0))
            betas.append(b)
    alpha, beta = np.array(alphas), np.array(betas)
    useful = alpha + beta * t_lo > 0
    return alpha[useful], beta[useful]


def _excess(a: float, b: float, left: Array, right: Array, ghat: Array) -> float:
    """Largest ``a + b·T − ghat_k/T³`` over every interval (concave on each: endpoints and the
    stationary point)."""
    cands = [left, right]
    with np.errstate(divide="ignore", invalid="ignore"):
        star = np.where((b < 0) & (ghat > 0), (3.0 * ghat / max(-b, 1e-300)) ** 0.25, left)
    cands.append(np.clip(star, left, right))
    best = -math.inf
    for tt in cands:
        best = max(best, float(np.max(a + b * tt - ghat / tt**3)))
    return best


def _key(sub: RobotProblem) -> str:
    """The block's geometry, limits and weights: blocks of equal keys have equal costs (on any
    robot), so they share samples and solvers."""
    h = hashlib.blake2b(digest_size=16)
    for arr in (sub.positions_deg, sub.limits.velocity, sub.limits.acceleration,
                sub.limits.jerk, sub.weights):
        h.update(np.ascontiguousarray(arr, dtype=float).tobytes())
    h.update(repr(sub.knot_stride).encode())
    return h.hexdigest()


def _durations(b: Block, t_lo: float, cycle_s: float) -> tuple[float, ...]:
    # (durations just above the least time are mostly infeasible for the discretised NLP, and an
    # infeasible solve costs as much as five feasible ones: the grid starts higher)
    hi = max(min(3.0 * b.original_s, cycle_s), t_lo * 1.5)
    grid = np.geomspace(t_lo * FIRST_SAMPLE, hi, SAMPLES)
    return tuple(float(x) for x in sorted({*grid.round(6), round(cycle_s, 6)}))


STENCIL = (3e-3, 0.05)
"""Least and largest relative spacing of the samples added around a duration: the spacing is
``STEP_REL`` over the curve's local log-slope of ``g``, within these."""
STEP_REL = 1.5e-3
REFINE_REL = 1e-3
SAMPLE_BUDGET = 3e-3
"""Blocks are sampled, largest possible error first, until what the rest may lose is at most
this share of the total."""
"""A block's lines are tightened at a duration where they lie more than this (relative) under
its sampled bound; a sample is added where the bound's step there exceeds it."""


class BlockBound:
    """The sampled block costs of a group, the lines they give, and their refinement at the
    durations a solve of the order MILP or LP lands on (outer approximation: every line added
    lies below the block's cost, so bounds only tighten)."""

    def __init__(self, lo: Array, hi: Array, jobs: dict[str, BlockJob], job_of: dict[int, str],
                 samples: dict[str, dict[float, float]]) -> None:
        self.lo, self.hi = lo, hi
        self.jobs, self.job_of, self.samples = jobs, job_of, samples
        self.lines: dict[int, tuple[Array, Array]] = {}
        self.steps: dict[str, dict[float, Array]] = {}
        """Per job key and sampled duration, the timing found (``compose`` slows it down to the
        duration a plan gives the block)."""
        self.layout: list[RobotBlocks] = []
        """Every robot's blocks and their duration columns (set by ``block_model``)."""
        self.n_refined = 0
        self.n_samples = 0
        self.sample_here = True
        """Refinement samples are solved at once in this process; ``False``: they are
        collected (``take_wanted``) for the caller to solve on its workers (``add``)."""
        self.version = 0
        """Grows with every batch of samples added (``add``)."""
        self._wanted: dict[str, set[float]] = {}
        self._requested: dict[str, set[float]] = {}
        self._curves: dict[str, tuple[int, Array, Array]] = {}  # by number of samples
        self.waiting: dict[str, list[int]] = {}
        """Columns of blocks whose samples are still being solved, by job key."""
        self.late: dict[cf.Future[list[Sample]], str] = {}
        """Those samples' futures (``arrive`` takes their answers)."""
        for col in job_of:
            a, b = self.initial_lines(col)
            if len(a):
                self.lines[col] = (a, b)

    def _curve(self, col: int) -> tuple[Array, Array]:
        key = self.job_of[col]
        pts = self.samples[key]
        have = self._curves.get(key)
        if have is not None and have[0] == len(pts):
            return have[1], have[2]
        t = np.array(sorted(pts))
        f = np.array([pts[x] for x in t])
        self._curves[key] = (len(pts), t, f)
        return t, f

    def initial_lines(self, col: int) -> tuple[Array, Array]:
        t, f = self._curve(col)
        return curve_lines(float(self.lo[col]), float(self.hi[col]), t, f)

    def _piece(self, col: int, duration: float) -> tuple[float, float]:
        """(ĝ of the interval holding ``duration``, the sample at the interval's right end;
        0 and ``inf`` past the last sample)."""
        t, f = self._curve(col)
        ok = np.isfinite(f)
        t, g = t[ok], np.minimum.accumulate(f[ok] * t[ok] ** 3)
        k = int(np.searchsorted(t, duration - 1e-12))
        if k >= len(t):
            return 0.0, math.inf
        return float(g[k]) * (1 - SAFETY), float(t[k])

    def _spacing(self, col: int, duration: float) -> float:
        """Stencil spacing at ``duration``: ``STEP_REL`` over the log-slope of ``g`` between the
        samples around it (the bound's step over one spacing is then about ``STEP_REL``)."""
        t, f = self._curve(col)
        ok = np.isfinite(f)
        t, g = t[ok], f[ok] * t[ok] ** 3
        k = int(np.searchsorted(t, duration))
        if k == 0 or k >= len(t) or g[k] <= 0 or g[k - 1] <= 0:
            return STENCIL[0]
        slope = math.log(g[k - 1] / g[k]) / math.log(t[k] / t[k - 1]) if t[k] > t[k - 1] else 0
        return float(min(max(STEP_REL / max(slope, 1e-9), STENCIL[0]), STENCIL[1]))

    def _left_level(self, col: int, duration: float) -> float:
        """``g`` of the sample left of ``duration`` (an upper bound of ``g`` there); ``inf``
        when there is none."""
        t, f = self._curve(col)
        ok = np.isfinite(f) & (t < duration)
        return float((f[ok] * t[ok] ** 3)[-1]) if ok.any() else math.inf

    def bound_at(self, col: int, duration: float) -> float:
        g, _ = self._piece(col, duration)
        return g / duration**3

    def _sample(self, key: str, duration: float) -> None:
        self._curves.pop(key, None)
        try:
            bs = _solver(self.jobs[key])
        except (AttributeError, TypeError, KeyError, IndexError):
            self.samples[key][duration] = _public_cost(self.jobs[key].robot, duration)
            return
        d = round(float(duration), 9)
        self.samples[key][d] = c = bs.cost(duration)
        if math.isfinite(c) and float(duration) in bs.solved:
            self.steps.setdefault(key, {})[d] = bs.solved[float(duration)]
        self.n_samples += 1

    def keep_steps(self, key: str, durations: Sequence[float], results: Sequence[Sample]
                   ) -> None:
        """The timings of sampled durations (``tabulate_steps``' answer), keyed as the costs."""
        mine = self.steps.setdefault(key, {})
        for t, (_, u) in zip(durations, results, strict=True):
            if u is not None:
                mine[t] = u

    def refine(self, durations: Array) -> dict[int, tuple[Array, Array]]:
        """New lines where the current ones lie notably below the sampled bound at
        ``durations``. The best line at ``d`` is the tangent of the bound there, lowered to stay
        under the bound's lower steps further right; where that lowering is large the block is
        sampled first at ``d`` and at ``d·(1 + STENCIL·2^j)`` (a geometric stencil, so the steps
        right of ``d`` shrink to the curve's own slope)."""
        new: dict[int, tuple[Array, Array]] = {}
        where: dict[int, float] = {}
        todo: dict[str, set[float]] = {}
        # How much each block's bound at d may lie under its cost: up to the level of the sample
        # left of d when the right one is far, else what the tangent loses to the steps.
        est: list[tuple[float, int]] = []
        total = 0.0
        for col in self.job_of:
            d = float(min(max(durations[col], self.lo[col]), self.hi[col]))
            where[col] = d
            g, right = self._piece(col, d)
            ell = g / d**3
            total += ell
            if right > d * (1 + self._spacing(col, d)):
                est.append(((self._left_level(col, d) - g) / d**3, col))
            else:
                a, b = self.lines.get(col, (np.zeros(0), np.zeros(0)))
                have = float(np.max(a + b * d)) if len(a) else 0.0
                if ell - have <= REFINE_REL * ell:
                    est.append((ell - have, col))  # the lines are tight here already
                    continue
                ta, tb = self.tangent(col, d)
                best = float(np.max(ta + tb * d)) if len(ta) else 0.0
                est.append((ell - best, col))
        est.sort(reverse=True)
        left_over = sum(e for e, _ in est)
        for e, col in est:
            if left_over <= SAMPLE_BUDGET * total or e <= REFINE_REL * total / len(est):
                break
            left_over -= e
            d = where[col]
            key = self.job_of[col]
            have_t = np.array(sorted({*self.samples[key], *self._requested.get(key, ())}))
            step = self._spacing(col, d)
            for x in (d, d * (1 + step), d * (1 + 3 * step)):
                x = round(float(min(max(x, self.lo[col]), self.hi[col])), 9)
                if not len(have_t) or np.min(np.abs(have_t - x)) > 0.2 * step * x:
                    todo.setdefault(key, set()).add(x)
        for key, xs in todo.items():
            if not self.sample_here:
                self._wanted.setdefault(key, set()).update(xs)
                self._requested.setdefault(key, set()).update(xs)
                continue
            for x in sorted(xs, reverse=True):
                self._sample(key, x)
        for col, d in where.items():
            g, _ = self._piece(col, d)
            if g <= 0:
                continue
            ell = g / d**3
            a, b = self.lines.get(col, (np.zeros(0), np.zeros(0)))
            have = float(np.max(a + b * d)) if len(a) else 0.0
            if ell - have <= REFINE_REL * ell:
                continue
            na, nb = self.tangent(col, d)
            if len(na) and float(np.max(na + nb * d)) > have:
                new[col] = (na, nb)
                self.lines[col] = (np.append(a, na), np.append(b, nb))
        self.n_refined += len(new)
        return new

    def arrive(self, key: str, results: Sequence[Sample]) -> dict[int, tuple[Array, Array]]:
        """The first samples of a block that was not sampled by the sampling deadline (its
        future was in ``late``): its columns get their cost lines, returned to be added."""
        durations = self.jobs[key].durations
        self.samples[key] = {t: c for t, (c, _) in zip(durations, results, strict=True)}
        self.keep_steps(key, durations, results)
        new: dict[int, tuple[Array, Array]] = {}
        for col in self.waiting.pop(key, []):
            self.job_of[col] = key
            a, b = self.initial_lines(col)
            if len(a):
                self.lines[col] = new[col] = (a, b)
        self.version += 1
        return new

    def want(self, durations: Array) -> int:
        """Ask for a sample of every sampled block at its duration in ``durations`` (a composed
        plan's: its cost there becomes exact, ``compose``); returns how many were asked."""
        n = 0
        for col, key in self.job_of.items():
            x = round(float(durations[col]), 9)
            if x in self.samples[key] or x in self._requested.get(key, ()):
                continue
            if not self.sample_here:
                self._wanted.setdefault(key, set()).add(x)
                self._requested.setdefault(key, set()).add(x)
            else:
                self._sample(key, x)
            n += 1
        return n

    def take_wanted(self) -> list[BlockJob]:
        """The refinement samples asked for since the last call, one job per block."""
        jobs = [BlockJob(key, self.jobs[key].robot, tuple(sorted(xs, reverse=True)))
                for key, xs in self._wanted.items()]
        self._wanted = {}
        return jobs

    def add(self, job: BlockJob, results: Sequence[Sample]) -> None:
        """The samples of ``job`` (``tabulate_steps``' answer), used by the next ``refine``."""
        self._curves.pop(job.key, None)
        at = [round(float(t), 9) for t in job.durations]
        self.samples[job.key].update(
            (t, float(c)) for t, (c, _) in zip(at, results, strict=True))
        self.keep_steps(job.key, at, results)
        self.n_samples += len(job.durations)
        self.version += 1

    def tangent(self, col: int, duration: float) -> tuple[Array, Array]:
        """The tangent of the sampled bound at ``duration``, lowered to lie below it."""
        t, f = self._curve(col)
        return curve_lines(float(self.lo[col]), float(self.hi[col]), t, f,
                           points=[duration])


def _sample_all(jobs: dict[str, BlockJob], pool: cf.Executor, deadline: float | None,
                late: dict[cf.Future[list[Sample]], str]
                ) -> dict[str, list[Sample]]:
    """The jobs' samples done by ``deadline`` (``time.perf_counter``), from ``pool``, largest
    blocks first; the futures of the others go to ``late`` (job key by future)."""
    order = sorted(jobs, key=lambda k: -len(jobs[k].robot.positions_deg))
    futures: dict[cf.Future[list[Sample]], str] = {}
    inline = getattr(pool, "runs_at_submit", False)
    for key in order:
        if inline and deadline is not None and time.perf_counter() >= deadline:
            break  # (jobs run at submit time here: the rest get no cost lines)
        futures[pool.submit(tabulate_steps, jobs[key])] = key
    left = None if deadline is None else max(deadline - time.perf_counter(), 0.0)
    done, _ = cf.wait(futures, timeout=left)
    out: dict[str, list[Sample]] = {}
    for fut in done:
        key = futures.pop(fut)
        try:
            out[key] = fut.result()
        except Exception:  # a worker lost: that block just gets no lines
            continue
    late.update(futures)
    return out


def block_model(problem: CellProblem, visits: Sequence[ZoneVisit], pool: cf.Executor,
                on_layout: Callable[[], None] | None = None, deadline: float | None = None
                ) -> tuple[TimingModel, BlockBound] | None:
    """The joint NLP's lower-bound model over block durations (module docstring) and its
    refiner, or ``None`` where it does not apply. Block costs are sampled on ``pool``;
    ``on_layout`` is called once the model is known to apply, before the sampling starts.
    Sampling stops at ``deadline`` (``time.perf_counter``): blocks not sampled by then have no
    cost lines (a weaker bound, still valid)."""
    if problem.mode != "full" or problem.limit_scale or problem.local_limits:
        return None
    if any(rp.energy_model is not None for rp in problem.robots):
        return None
    cycle = problem.cycle_time_s
    lo: list[float] = []
    hi: list[float] = []
    rows: list[Row] = []
    events: dict[tuple[str, int, bool], tuple[np.ndarray, np.ndarray, float]] = {}
    free: list[tuple[int, RobotProblem, Block, float]] = []  # column, robot, block, t_lo
    layout: list[RobotBlocks] = []
    for rp in problem.robots:
        mine = [v for v in visits if v.robot == rp.robot_id]
        must = {i for v in mine for i in (v.enter_guard_index, v.leave_guard_index)}
        blocks = blocks_of(rp, problem.mode, must)
        cols: list[int] = []
        layout.append(RobotBlocks(rp, blocks, []))
        const = 0.0
        at: dict[int, tuple[tuple[int, ...], float]] = {}
        inner: set[int] = set()
        for b in blocks:
            now = (tuple(cols), const)
            at.setdefault(b.start, now)
            layout[-1].cols.append(len(lo) if b.kind == "free" or (
                b.kind == "dwell" and b.max_s > b.min_s) else None)
            if b.kind == "free":
                steps = np.diff(rp.positions_deg[b.knots], axis=0)
                t_lo, _ = minimum_motion_time(steps, rp.limits.velocity, rp.limits.acceleration,
                                              rp.limits.jerk)
                col = len(lo)
                lo.append(max(t_lo, 1e-6))
                hi.append(cycle)
                free.append((col, rp, b, max(t_lo, 1e-6)))
                cols.append(col)
                inner |= set(range(b.start + 1, b.stop))
                at.setdefault(b.stop, (tuple(cols), const))
            elif b.kind == "dwell" and b.max_s > b.min_s:
                col = len(lo)
                lo.append(b.min_s)
                hi.append(min(b.max_s, cycle))
                cols.append(col)
                at[b.stop] = (tuple(cols), const)
            else:
                const += b.original_s
                at[b.stop] = (tuple(cols), const)
        rows.append((-math.inf, cycle - const, np.array(cols, dtype=np.int32),
                     np.ones(len(cols))))
        for index in must:
            for late in (False, True):
                if index in at:
                    c, k = at[index]
                elif index in inner:
                    return None  # an event inside a motion: the NLP couples it inside
                else:
                    b = next(b for b in blocks if b.start <= index <= b.stop)
                    c, k = at[b.stop if late else b.start]
                events[(rp.robot_id, index, late)] = (np.array(c, dtype=np.int32),
                                                      np.ones(len(c)), k)
    # Each block's longest possible time: its robot's room less the others' least durations.
    lo_arr, hi_arr = np.array(lo), np.array(hi)
    for _, room, idx, _ in rows:
        total = float(lo_arr[idx].sum())
        for c in idx:
            hi_arr[c] = min(hi_arr[c], max(room - (total - lo_arr[c]), lo_arr[c]))
    jobs: dict[str, BlockJob] = {}
    job_of: dict[int, str] = {}
    for col, rp, b, t_lo in free:
        sub = block_problem(rp, b)
        if sub is None:
            continue  # no cost lines: a weaker (still valid) bound for this block
        durations = _durations(b, t_lo, cycle)
        key = _key(sub)
        jobs.setdefault(key, BlockJob(key, sub, durations))
        job_of[col] = key
    if on_layout is not None:
        on_layout()
    unsampled: dict[cf.Future[list[Sample]], str] = {}
    results = _sample_all(jobs, pool, deadline, unsampled)
    samples = {key: {t: c for t, (c, _) in zip(jobs[key].durations, res, strict=True)}
               for key, res in results.items()}
    waiting: dict[str, list[int]] = {}
    for col in [c for c, key in job_of.items() if key not in samples]:
        # not sampled in time: no cost lines until its samples arrive (``BlockBound.arrive``)
        waiting.setdefault(job_of.pop(col), []).append(col)
    bb = BlockBound(lo_arr, hi_arr, jobs, job_of, samples)
    bb.waiting, bb.late, bb.layout = waiting, unsampled, layout
    for key, res in results.items():
        bb.keep_steps(key, jobs[key].durations, res)
    lines = {**{c: (np.zeros(0), np.zeros(0)) for cs in waiting.values() for c in cs},
             **bb.lines}
    return TimingModel(lo_arr, hi_arr, rows, lines, 0.0, events, exact=True), bb


__all__ = ["BlockBound", "BlockJob", "BlockSolver", "RobotBlocks", "Sample", "block_model",
           "block_problem", "curve_lines", "tabulate", "tabulate_batch", "tabulate_steps"]
