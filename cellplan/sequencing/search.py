"""The search for the best zone order: exhaustive for small cells, MILP-guided for large ones.

Candidates are scored by a worker function (default ``score_order``: the re-timing NLP) on any
``concurrent.futures.Executor``; what is shipped is a plain ``CellProblem`` (picklable), solver
objects are built inside the worker.

- ``exhaustive``: every combination of zone orders; deadlocks are pruned on the precedence graph
  and reported with their cycle; all others are scored. Proven when every score came back.
- ``milp``: orders are proposed by increasing lower bound and scored while the next bound,
  scaled by κ, can still beat the best score. κ is the smallest ratio score/bound seen so far
  (``bound_scale`` fixes it instead; 1.0 is rigorous when the bounds are bounds of the scorer's
  cost). Where the NLP's block costs apply (``blockmodel``) the proposer is the branch and bound
  over pair precedences (``branch.OrderTree``) on their lines, worked while the NLPs run, with
  dives for early orders; else the order MILP (``milp.OrderMilp``) on the convex surrogate.
  Out of time, the gap is reported.
- with the block model, the first plan is *composed* (``compose``: every block timed alone in
  its order's LP durations, from the samples), seconds after the sampling; it is the incumbent
  until the joint NLP, started from it, confirms a cheaper one. A local search from the best
  order (``improve``) and the dives keep free workers busy while the tree works.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from typing import Any, Literal

from cellplan import iterations
from cellplan.retime.problem import CellProblem, RetimeResult, Status, ZoneConstraint
from cellplan.sequencing.graph import find_deadlock, robot_graph
from cellplan.sequencing.orders import (
    ZoneOrder,
    all_orders,
    constraints_of,
    count_orders,
    original_order,
)
from cellplan.sequencing.result import Candidate, SearchResult
from cellplan.zones import ZoneVisit

Scorer = Callable[[CellProblem], RetimeResult]
Strategy = Literal["auto", "exhaustive", "milp"]
Progress = Callable[[str, int, int], None]
REL_TOL = 1e-9
INLINE_BELOW = 3
SAMPLE_SHARE = 0.3
"""Share of the time limit the block sampling may take (the blocks left have no cost lines)."""
SAMPLE_JOBS = 2
"""Refinement sample jobs in flight at once (they share the workers with the NLP scores)."""
LIST_WAIT_S = 0.05
"""How long filling a free worker waits for the tree's next order by bound before diving."""
RECOMPOSE_WITHIN = 0.02
"""A composed plan within this (relative) of the best gets samples at its own durations."""
RECOMPOSE_TOP = 2
"""How many of the cheapest composed plans are composed again as samples arrive."""
WALK_S = 0.1
"""How long one step of the local search (``improve``) may look for a better neighbour."""
MAX_STALE_DIVES = 3
"""After this many dives in a row that found no new order, only the local search fills
free workers (until a dive finds one again: never, so the tree's time goes to listing)."""
REFILL_S = 0.5
"""With a worker free, the tree's work is interrupted this often to send it an order."""
MIN_NLP_S = 1.0
"""The least time limit of an NLP score sent close to the search's deadline."""
"""How long filling a free worker waits for the tree's next order by bound before diving."""
"""Refinement sample jobs in flight at once (they share the workers with the NLP scores)."""


def score_order(problem: CellProblem) -> RetimeResult:
    """Worker: re-time ``problem`` with the NLP; never raises (a crash is SOLVER_FAILED)."""
    from cellplan.retime import solve

    try:
        return solve(problem)
    except Exception as e:  # a worker must report, not die
        return RetimeResult(Status.SOLVER_FAILED, message=f"{type(e).__name__}: {e}")


def score_order_from(problem: CellProblem, x0: Any) -> RetimeResult:
    """Worker: ``score_order`` started from ``x0`` (the variables of a composed plan of the same
    order, ``sequencing.compose``) instead of the recorded timing."""
    from cellplan.retime import solve

    try:
        return solve(problem, warm_start=RetimeResult(Status.OK, x=x0))
    except Exception as e:  # a worker must report, not die
        return RetimeResult(Status.SOLVER_FAILED, message=f"{type(e).__name__}: {e}")


def score_surrogate(problem: CellProblem) -> RetimeResult:
    """Worker: the exact convex surrogate of ``problem`` as a result (benchmarks and tests).

    ``timings`` give every posture's time (linear in the index inside each surrogate piece).
    """
    from cellplan.sequencing.milp import exact_surrogate
    from cellplan.sequencing.surrogate import posture_times

    t0 = time.perf_counter()
    out = exact_surrogate(problem)
    if out is None:
        return RetimeResult(Status.INFEASIBLE, message="surrogate infeasible",
                            solve_s=time.perf_counter() - t0)
    cost, pieces, durations = out
    timings = {p.robot_id: posture_times(p, d) for p, d in zip(pieces, durations, strict=True)}
    return RetimeResult(Status.OK, cost=cost, timings=timings, solve_s=time.perf_counter() - t0)


def problem_for(base: CellProblem, order: ZoneOrder, visits: Sequence[ZoneVisit],
                margin_s: float) -> CellProblem:
    """``base`` with the zone constraints of ``order`` (its own constraints are kept)."""
    extra = [
        ZoneConstraint(c.first[0], c.first_leave_index, c.second[0], c.second_enter_index,
                       margin_s)
        for c in constraints_of(order, visits)
    ]
    return dataclasses.replace(base, constraints=[*base.constraints, *extra])


class _Inline(cf.Executor):
    """Runs each job at submit time, in this process (when no executor is given)."""

    runs_at_submit = True

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future[Any]:
        fut: cf.Future[Any] = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except Exception as e:
            fut.set_exception(e)
        return fut


def _received(pool: cf.Executor, fut: cf.Future[RetimeResult]) -> RetimeResult:
    """A scored order's result. One from a worker process adds its solver iterations to this
    process's counts (the progress display); an inline solve counted them as it ran."""
    result = fut.result()
    if not isinstance(pool, _Inline):
        iterations.count("IPOPT", result.iterations)
    return result


def _candidate(order: ZoneOrder, result: RetimeResult, bound: float | None) -> Candidate:
    ok = result.status is Status.OK and math.isfinite(result.cost)
    return Candidate(order, result.status.value, result.cost if ok else None, bound,
                     result.message, None, result)


def _failed(order: ZoneOrder, err: BaseException, bound: float | None) -> Candidate:
    return Candidate(order, Status.SOLVER_FAILED.value, None, bound,
                     f"{type(err).__name__}: {err}", None, None)


def search(
    problem: CellProblem,
    visits: Sequence[ZoneVisit],
    *,
    margin_s: float,
    executor: cf.Executor | None = None,
    scorer: Scorer = score_order,
    strategy: Strategy = "auto",
    max_exhaustive: int = 64,
    time_limit_s: float | None = None,
    bound_scale: float | None = None,
    max_in_flight: int | None = None,
    inline_below: int = INLINE_BELOW,
    progress: Progress | None = None,
    screen: bool = True,
    bounds_valid: bool = True,
) -> SearchResult:
    """The best zone order for ``problem`` (a cell problem without zone constraints).

    In: the shared visits (``zones.shared_visits``), the zone margin, where to score. ``auto``
    searches exhaustively when there are at most ``max_exhaustive`` combinations. Fewer than
    ``inline_below`` exhaustive candidates are scored in this process: starting worker
    processes costs more than a couple of small solves.

    Anytime: with ``time_limit_s`` no new order is scored after the limit once an order has a
    score (the first score is awaited, so there is always a plan when one order can be timed);
    the result says ``timed_out`` and the gap to the best bound. ``screen``: the MILP search
    gives each proposed order a cheap first score, the exact convex surrogate of that order (a
    lower bound of its NLP cost, at least the MILP's bound), and sends orders to the NLP in
    increasing screen order, skipping those whose screen cannot beat the best NLP score.
    ``bounds_valid=False`` (the energy objective): bounds still order the search, but nothing
    is proven by them and no gap is stated.
    Out: a ``SearchResult`` (best order and its result, every candidate). Never raises for a
    candidate that fails; ``best`` is ``None`` when no order could be timed.
    """
    t0 = time.perf_counter()
    n_orders = count_orders(visits)
    if strategy == "auto":
        strategy = "exhaustive" if n_orders <= max_exhaustive else "milp"
    pool = executor if executor is not None else _Inline()
    if max_in_flight is None:
        width = getattr(executor, "worker_count", None) or getattr(executor, "_max_workers", 1)
        max_in_flight = int(width or 1) if executor else 1
    deadline = None if time_limit_s is None else t0 + time_limit_s
    if strategy == "exhaustive":
        if n_orders < inline_below:
            pool = _Inline()
        res = _exhaustive(problem, visits, margin_s, pool, scorer, deadline,
                          max(1, max_in_flight) if executor is not None else 1, progress)
    else:
        res = _milp(problem, visits, margin_s, pool, scorer, deadline, bound_scale,
                    max(1, max_in_flight), progress, screen, bounds_valid)
    first = None if res.first_plan_s is None else res.first_plan_s - t0  # (was a clock time)
    return dataclasses.replace(res, n_orders=n_orders, elapsed_s=time.perf_counter() - t0,
                               first_plan_s=first)


def _past(deadline: float | None) -> bool:
    return deadline is not None and time.perf_counter() >= deadline


def _wait_s(deadline: float | None, best: Candidate | None) -> float | None:
    """How long to wait for a score: until the deadline, or without limit while there is no
    incumbent yet (the first score is awaited)."""
    if deadline is None or best is None:
        return None
    return max(deadline - time.perf_counter(), 0.0)


def _report(progress: Progress | None, best: Candidate | None, lower: float | None,
            done: int, total: int) -> None:
    """Progress with the incumbent and the bound, e.g. ``sequencing: best 1.23e+05, bound
    1.21e+05 (gap 1.6 %)``."""
    if progress is None:
        return
    phase = "sequencing"
    if best is not None and best.cost is not None:
        phase += f": best {best.cost:.6g}"
        if lower is not None and math.isfinite(lower):
            low = min(lower, best.cost)
            gap = 100 * (best.cost - low) / best.cost if best.cost > 0 else 0.0
            phase += f", bound {low:.6g} (gap {gap:.2f} %)"
    progress(phase, done, total)


def _exhaustive(problem: CellProblem, visits: Sequence[ZoneVisit], margin_s: float,
                pool: cf.Executor, scorer: Scorer, deadline: float | None, width: int,
                progress: Progress | None) -> SearchResult:
    base = robot_graph(visits)
    cands: list[Candidate] = []
    todo: list[ZoneOrder] = []
    for order in all_orders(visits):
        dead = find_deadlock(visits, order, base)
        if dead is not None:
            cands.append(Candidate(order, dead.kind, None, None, dead.reason, dead.cycle, None))
            continue
        todo.append(order)
    total = len(todo)
    todo.reverse()
    in_flight: dict[cf.Future[RetimeResult], ZoneOrder] = {}
    best: Candidate | None = None
    done = 0
    timed_out = False
    while todo or in_flight:
        if best is not None and _past(deadline):
            timed_out = True
            break
        while todo and len(in_flight) < width:
            order = todo.pop()
            in_flight[pool.submit(scorer, problem_for(problem, order, visits, margin_s))] = order
        finished, _ = cf.wait(in_flight, timeout=_wait_s(deadline, best),
                              return_when=cf.FIRST_COMPLETED)
        for fut in finished:
            order = in_flight.pop(fut)
            try:
                cand = _candidate(order, _received(pool, fut), None)
            except Exception as e:
                cand = _failed(order, e, None)
            cands.append(cand)
            if cand.cost is not None and (best is None or cand.cost < (best.cost or 0.0)):
                best = cand
            done += 1
            _report(progress, best, None, done, total)
    for fut, order in in_flight.items():
        fut.cancel()
        cands.append(Candidate(order, "not scored", None, None, "time limit reached", None, None))
    for order in reversed(todo):
        cands.append(Candidate(order, "not scored", None, None, "time limit reached", None, None))
    best = min((c for c in cands if c.cost is not None), key=lambda c: c.cost or 0.0,
               default=None)
    unknown = any(c.status in ("not scored", "solver_failed", "timeout") for c in cands)
    return SearchResult(
        best=best, candidates=_sorted(cands), strategy="exhaustive", n_orders=0,
        n_scored=len([c for c in cands if c.result is not None]),
        n_pruned=len([c for c in cands if c.cycle is not None]),
        lower_bound=None if unknown or best is None else best.cost,
        proven=not unknown,
        gap=(0.0 if best is not None else None) if not unknown else math.inf, elapsed_s=0.0,
        timed_out=timed_out,
    )


def _screen(problem: CellProblem) -> float:
    """The cheap first score of one order: its exact convex surrogate (``inf`` when even the
    surrogate, a relaxation of the NLP, cannot be timed)."""
    from cellplan.sequencing.milp import exact_surrogate

    out = exact_surrogate(problem)
    return math.inf if out is None else out[0]


def _milp(problem: CellProblem, visits: Sequence[ZoneVisit], margin_s: float, pool: cf.Executor,
          scorer: Scorer, deadline: float | None, bound_scale: float | None, width: int,
          progress: Progress | None, screen: bool, bounds_valid: bool) -> SearchResult:
    from cellplan.sequencing.blockmodel import BlockJob, block_model, tabulate_batch
    from cellplan.sequencing.branch import OrderTree
    from cellplan.sequencing.compose import compose
    from cellplan.sequencing.improve import LocalSearch
    from cellplan.sequencing.milp import OrderMilp

    # The NLP's own block costs bound the orders (``blockmodel``) where they apply, the bounds
    # are meant to prove something and the scorer is that NLP; else the convex surrogate.
    in_flight: dict[cf.Future[RetimeResult], tuple[ZoneOrder, float]] = {}
    seen: set[str] = set()

    def job(order: ZoneOrder) -> CellProblem:
        """The NLP of ``order``: once there is a plan, it may take no longer than what is left
        of the limit; until then it may take the solver's own (capping a score sent while the
        first one runs made both fail at 12x6 under load: no plan before 148 s)."""
        out = problem_for(problem, order, visits, margin_s)
        if deadline is not None and best is not None:
            left = max(deadline - time.perf_counter(), MIN_NLP_S)
            out = dataclasses.replace(out, time_limit_s=min(out.time_limit_s, left))
        return out

    recorded: ZoneOrder | None = original_order(visits)
    if recorded is not None and find_deadlock(visits, recorded, robot_graph(visits)) is not None:
        recorded = None

    def send_recorded() -> None:
        """The recorded order goes to the NLP, as the first one: a safe plan (and an incumbent
        for the bounds) as early as the NLP allows, and the recorded order's own score (the
        order kept unless another beats it, ``choice``)."""
        if recorded is not None and recorded.label not in seen:
            in_flight[pool.submit(scorer, job(recorded))] = (recorded, -math.inf)
            seen.add(recorded.label)

    sample_by = (None if deadline is None
                 else time.perf_counter() + SAMPLE_SHARE * max(deadline - time.perf_counter(), 0))
    # (the block sampling runs first, on every worker: its samples compose the first plan,
    # ``compose``, far sooner than a joint NLP; the recorded order's NLP follows, warm-started)
    blocks = (block_model(problem, visits, pool, deadline=sample_by)
              if bounds_valid and scorer is score_order else None)
    milp: OrderMilp | OrderTree
    tree: OrderTree | None = None
    # Refinement samples asked for by the bounds, solved on the workers.
    # (value: the jobs, and whether the future answers a batch of them or one job)
    sampling: dict[cf.Future[Any], tuple[list[BlockJob], bool]] = {}
    if blocks is not None:
        exact = OrderMilp(problem, visits, margin_s, model=blocks[0])
        bb = blocks[1]
        bb.sample_here = False
        exact.refine = bb.refine
        exact.deadline = deadline
        milp = tree = OrderTree(exact)
        tree.version = lambda: bb.version
        sampling.update({f: ([bb.jobs[key]], False) for f, key in bb.late.items()})
    else:
        milp = OrderMilp(problem, visits, margin_s)
        milp.deadline = deadline
    # With the block model one worker is kept from the joint NLPs (each takes many seconds)
    # for the block samples, which bring composed plans and bounds towards the optimum.
    nlp_width = max(width - 1, 1) if blocks is not None else width
    cands: list[Candidate] = []
    ratios: list[float] = []
    best: Candidate | None = None
    first_at: float | None = None
    composed: dict[str, Candidate] = {}
    """Composed plans (``compose``) by order label: safe timings, upper bounds of their orders'
    joint optimum, the incumbent until the joint NLP confirms one."""

    def consider(cand: Candidate) -> None:
        nonlocal best, first_at
        if cand.cost is None:
            return
        if best is None or cand.cost < (best.cost or 0.0):
            if first_at is None:
                first_at = time.perf_counter()
            best = cand

    composed_at: dict[str, int] = {}  # label -> the samples' version it was composed with

    def try_compose(order: ZoneOrder, bound: float | None = None, again: bool = False) -> None:
        """Compose a plan of ``order`` (cheap: one LP) where the block model allows it, and ask
        for samples at its durations; ``again``: compose it anew (a cheaper plan replaces it)."""
        if blocks is None or tree is None or (order.label in composed_at and not again):
            return
        composed_at[order.label] = blocks[1].version
        constraints = problem_for(problem, order, visits, margin_s).constraints
        res = compose(tree.milp, blocks[1], order, constraints, problem.cycle_time_s)
        if res is None:
            return
        if best is None or res.cost <= (best.cost or 0.0) * (1 + RECOMPOSE_WITHIN):
            # promising: its blocks are sampled at its durations, to compose it again exactly
            compose(tree.milp, blocks[1], order, constraints, problem.cycle_time_s, refine=True)
        if bound is None:
            bound = tree.order_bound(order)
        old = composed.get(order.label)
        if old is not None and (old.cost or 0.0) <= res.cost:
            return
        if old is not None and old.lower_bound is not None:
            bound = max(bound, old.lower_bound)
        cand = Candidate(order, Status.OK.value, res.cost, bound,
                         "decomposed: every solver block timed alone in the durations of the "
                         "order's timing LP (not confirmed by the joint NLP)", None, res)
        composed[order.label] = cand
        consider(cand)

    def recompose() -> None:
        """The cheapest composed plans once more with the samples solved since (at their own
        durations: an outer approximation step, Kelley's, that brings each composed plan and
        its order's bound towards its joint optimum from both sides)."""
        if blocks is None or tree is None:
            return
        now = blocks[1].version
        for c in sorted(composed.values(), key=lambda c: c.cost or 0.0)[:RECOMPOSE_TOP]:
            if composed_at.get(c.order.label) != now:
                try_compose(c.order, tree.order_bound(c.order), again=True)

    def submit(order: ZoneOrder, bound: float) -> None:
        """The joint NLP of ``order``, started from its composed plan when it has one."""
        have = composed.get(order.label)
        x0 = None if have is None or have.result is None else have.result.x
        fut = (pool.submit(score_order_from, job(order), x0) if x0 is not None
               else pool.submit(scorer, job(order)))
        in_flight[fut] = (order, bound)
        seen.add(order.label)

    if blocks is not None and recorded is not None:
        try_compose(recorded)
        if recorded.label not in composed:
            send_recorded()  # no composed plan: the NLP makes the first one
            for fut, (order, _) in list(in_flight.items()):  # the recorded order's own bound
                in_flight[fut] = (order, milp.order_bound(order))
        _report(progress, best, None, 0, 1)
    pending: tuple[ZoneOrder, float] | None = None
    # Listed by the MILP, screened, not yet sent: (screen bound, MILP bound, order).
    queue: list[tuple[float, float, ZoneOrder]] = []
    lookahead = 2 * width if screen else 1
    timed_out = False
    # The MILP lists orders by increasing bound: every order not listed yet has a bound of at
    # least the last one listed (and of the last solve's dual bound, ``unlisted``).
    last_bound = -math.inf

    def unlisted() -> float:
        """A lower bound of every order the MILP has not listed yet."""
        return max(last_bound, milp.rest_bound)

    def screen_of(order: ZoneOrder, bound: float) -> float:
        if blocks is not None:
            return milp.order_bound(order)
        return _screen(problem_for(problem, order, visits, margin_s))

    def kappa() -> float:
        if bound_scale is not None:
            return bound_scale
        return min(ratios) if ratios else 1.0

    def beaten(bound: float) -> bool:
        if best is None or best.cost is None or (not ratios and bound_scale is None):
            return False
        return kappa() * bound >= best.cost * (1 - REL_TOL)

    def refill() -> None:
        nonlocal pending, last_bound
        while len(queue) < lookahead and not (best is not None and _past(deadline)):
            if pending is None:
                if tree is None:
                    pending = milp.next()
                elif (pending := tree.next(until=time.perf_counter() + LIST_WAIT_S)) is None:
                    # No order listed yet by bound: a dive finds a good one to score meanwhile
                    # (listed again, and skipped, in its turn), once every block has its cost
                    # lines (before, the dive has little to go by).
                    if (not queue and len(in_flight) < nlp_width and not tree.exhausted
                            and (blocks is None or not blocks[1].waiting or not in_flight)):
                        dove = tree.dive() if dives[0] < MAX_STALE_DIVES else None
                        if dove is not None and dove[0].label not in seen and not beaten(
                                dove[1]):
                            try_compose(dove[0], dove[1])
                            queue.append((dove[1], dove[1], dove[0]))
                            dives[0] = 0
                        else:
                            dives[0] += 1  # (a dive tends to end at the leaf it ended at)
                            walk()
                    break
                if pending is None:
                    break
                last_bound = max(last_bound, pending[1])
            if beaten(pending[1]):
                break  # this and every later order: bounded
            order, bound = pending
            low = bound
            if screen and (best is not None or in_flight or queue):
                # (the first order goes to the NLP at once: nothing to compare it with yet)
                low = max(bound, screen_of(order, bound))
            try_compose(order, low)
            queue.append((low, bound, order))
            pending = None
        queue.sort(key=lambda q: (q[0], q[2].label))

    ls = LocalSearch(visits, milp.order_bound) if tree is not None else None
    ls_root: list[str] = []  # the labels of the orders the walk started from
    dives = [0]  # dives in a row that found no new order

    def walk() -> None:
        """One step of the local search (``improve``): from the best order, or, at a local
        minimum, from the order of least bound not walked from yet; a neighbour of lower bound
        goes to the queue, composed."""
        if ls is None or best is None:
            return
        start: Candidate | None = None
        if best.order.label not in ls_root:
            start = best
        elif ls.stuck:
            known = [c for c in [*composed.values(), *cands] if c.order.label not in ls_root
                     and c.lower_bound is not None and math.isfinite(c.lower_bound)]
            start = min(known, key=lambda c: c.lower_bound or 0.0, default=None)
        if start is not None:
            ls_root.append(start.order.label)
            low = start.lower_bound
            ls.start(start.order, low if low is not None and math.isfinite(low)
                     else milp.order_bound(start.order))
        found = ls.step(time.perf_counter() + WALK_S)
        if found is not None and found[0].label not in seen and not beaten(found[1]):
            try_compose(found[0], found[1])
            queue.append((found[1], found[1], found[0]))

    def lower_now() -> float:
        rest = [b for _, b in in_flight.values()] + [q[0] for q in queue]
        if pending is not None:
            rest.append(pending[1])
        elif not milp.exhausted:
            rest.append(unlisted())
        return kappa() * min(rest) if rest else math.inf

    def settled() -> bool:
        """Every order in flight, listed or not listed yet is bounded by the best score."""
        if best is None or queue or not all(beaten(b) for _, b in in_flight.values()):
            return False
        if pending is not None:
            return beaten(pending[1])
        return milp.exhausted or beaten(unlisted())

    def submit_samples() -> None:
        if blocks is None or len(sampling) >= SAMPLE_JOBS or (best is not None
                                                              and _past(deadline)):
            return
        jobs = blocks[1].take_wanted()
        n = min(len(jobs), SAMPLE_JOBS - len(sampling))
        for k in range(n):
            batch = jobs[k::n]
            sampling[pool.submit(tabulate_batch, batch)] = (batch, True)

    def wait_and_explore() -> set[cf.Future[RetimeResult]]:
        """Wait for NLP scores; meanwhile expand the order tree and add refinement samples as
        they come back. Empty at the deadline, and (to fill a free worker) when the tree's
        next order is known, when the last block samples arrived, or every ``REFILL_S``."""
        since = time.perf_counter()
        walked = since
        while True:
            if time.perf_counter() - walked >= REFILL_S and not (best is not None
                                                                  and _past(deadline)):
                walk()  # (the local search shares this process with the tree)
                walked = time.perf_counter()
            free = len(in_flight) < nlp_width and not (best is not None and _past(deadline))
            if free and tree is not None and (
                    (pending is None and tree.ready())
                    or time.perf_counter() - since >= REFILL_S):
                return set()
            submit_samples()
            grow = tree is not None and tree.can_advance()
            timeout = 0.0 if grow else _wait_s(deadline, best)
            watch: list[cf.Future[Any]] = [*in_flight, *sampling]
            done, _ = cf.wait(watch, timeout=timeout, return_when=cf.FIRST_COMPLETED)
            nudge = False
            for fut in [f for f in done if f in sampling]:
                batch, many = sampling.pop(fut)
                try:
                    answers = fut.result() if many else [fut.result()]
                except Exception:
                    continue  # a lost sample only leaves the bound where it is
                assert blocks is not None and tree is not None
                for job, costs in zip(batch, answers, strict=True):
                    if job.key not in blocks[1].waiting:
                        blocks[1].add(job, costs)
                        continue
                    # a block's first samples: its cost lines
                    for col, (a, b) in blocks[1].arrive(job.key, costs).items():
                        tree.milp.add_lines(col, a, b)
                    if recorded is not None and not blocks[1].waiting:
                        try_compose(recorded, again=True)  # every block is sampled now
                        nudge = len(in_flight) < nlp_width
                recompose()
            if nudge:
                return set()
            scored = {f for f in done if f in in_flight}
            if scored:
                return scored
            if grow:
                assert tree is not None
                tree.advance(time.perf_counter() + 0.1)
            elif not done:
                return set()

    def to_confirm() -> ZoneOrder | None:
        """A composed plan's order for the joint NLP before the tree's: the recorded order
        (its own score decides whether it is kept), then the best composed one."""
        for c in (composed.get(recorded.label) if recorded is not None else None, best):
            if c is not None and c.order.label in composed and c.order.label not in seen:
                return c.order
        return None

    while True:
        if best is not None and _past(deadline):
            timed_out = True
            break
        while len(in_flight) < nlp_width:
            confirm = to_confirm()
            if confirm is not None:
                submit(confirm, composed[confirm.label].lower_bound or -math.inf)
                continue
            refill()
            if not queue:
                break
            low, bound, order = queue.pop(0)
            if order.label in seen:
                continue  # scored already (the recorded order, sent first)
            seen.add(order.label)
            if beaten(low):
                cands.append(Candidate(order, "bounded", None, low,
                                       "not scored: its surrogate bound cannot beat the best "
                                       "score", None, None))
                continue
            submit(order, low)
        if not in_flight and best is None and _past(deadline):
            # No plan yet: the search goes on until it has one.
            if tree is not None:
                tree.milp.deadline = None
                tree.stopped = False
            elif isinstance(milp, OrderMilp):
                milp.deadline = None
        if not in_flight:
            if tree is not None and pending is None and not queue and not tree.stopped:
                # Nothing to score yet: the tree works until it lists its next order.
                pending = tree.next()
                if pending is not None:
                    last_bound = max(last_bound, pending[1])
                    continue
            break
        if settled():
            break  # what is still being scored cannot beat the best: proven
        finished = wait_and_explore()
        for fut in finished:
            order, bound = in_flight.pop(fut)
            try:
                cand = _candidate(order, _received(pool, fut), bound)
            except Exception as e:
                cand = _failed(order, e, bound)
            cands.append(cand)
            if cand.cost is not None:
                if bound > 0 and math.isfinite(bound):
                    ratios.append(cand.cost / bound)
                consider(cand)
            _report(progress, best, lower_now() if bounds_valid else None, len(cands),
                    len(cands) + len(in_flight) + len(queue) + 1)
    for fut, (order, bound) in in_flight.items():
        fut.cancel()
        cands.append(Candidate(order, "not scored", None, bound, "time limit reached", None, None))
    for sfut in sampling:
        sfut.cancel()
    for low, _, order in queue:
        cands.append(Candidate(order, "not scored", None, low, "time limit reached", None, None))
    unknown = [c.lower_bound for c in cands
               if c.status in ("not scored", "solver_failed", "timeout")
               and c.lower_bound is not None]
    n_scored = len([c for c in cands if c.result is not None])
    cands = _with_composed(cands, composed)
    if best is not None:
        best = next((c for c in cands if c.order == best.order and c.cost == best.cost), best)
    rest: float | None = pending[1] if pending is not None else None
    if rest is None and not milp.exhausted and math.isfinite(unlisted()):
        rest = unlisted()
    elif rest is None and not milp.exhausted:
        rest = -math.inf
    bounds = [b * kappa() for b in [*unknown, rest] if b is not None]
    # Orders the MILP has not listed have bounds >= every listed one: min(bounds) covers them.
    lower_rest = min(bounds) if bounds else (math.inf if milp.exhausted else -math.inf)
    gap: float | None
    if not bounds_valid:
        proven, lower, gap = False, math.inf, None
    elif best is not None and best.cost is not None:
        proven = lower_rest >= best.cost * (1 - 1e-6)
        lower = min(lower_rest, best.cost)
        gap = 0.0 if proven or best.cost <= 0 else (best.cost - lower) / best.cost
    else:
        proven = math.isinf(lower_rest) and lower_rest > 0
        lower = lower_rest
        gap = None if proven else math.inf
    if pending is not None and not timed_out:
        cands.append(Candidate(pending[0], "bounded", None, pending[1],
                               "not scored: the bound of this and every later order cannot "
                               "beat the best score", None, None))
    return SearchResult(
        best=best, candidates=_sorted(cands), strategy="milp", n_orders=0,
        n_scored=n_scored,
        n_pruned=tree.n_pruned if tree is not None else 0,
        lower_bound=None if math.isinf(lower) else lower, proven=proven, gap=gap,
        elapsed_s=0.0, bound_scale=kappa(), milp_solves=milp.n_solves, timed_out=timed_out,
        bounds_valid=bounds_valid, first_plan_s=first_at,
    )


def _with_composed(cands: list[Candidate], composed: dict[str, Candidate]) -> list[Candidate]:
    """One candidate per order: an order's composed plan stands in for its joint NLP score when
    that is missing, failed, or dearer (a local optimum above the composed timing)."""
    out = list(cands)
    for label, dc in composed.items():
        mine = [c for c in out if c.order.label == label]
        joint = [c for c in mine if c.cost is not None]
        if joint and (joint[0].cost or 0.0) <= (dc.cost or 0.0):
            continue
        why = dc.reason
        if joint:
            why += f"; its joint NLP found {joint[0].cost:.6g}"
        elif mine:
            why += f"; its joint NLP: {mine[0].status} ({mine[0].reason})"
        out = [c for c in out if c.order.label != label]
        out.append(dataclasses.replace(dc, reason=why))
    return out


def _sorted(cands: list[Candidate]) -> list[Candidate]:
    return sorted(cands, key=lambda c: (c.cost is None, c.cost or 0.0, c.order.label))


__all__ = ["problem_for", "score_order", "score_order_from", "score_surrogate", "search"]
