"""Projection onto a stratum (Gauss-Newton, least W-norm), relabelled by the set it reaches."""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from stratcli.distance import Geometry
from stratcli.scene import PairSpec
from stratcli.stratum import Anchor, Rows, licq_rank, stack_rows

__all__ = ["Projection", "Projector"]

# a held contact, and a pinned one's gap, may end a step or a projection this many contact
# tolerances below zero (`Projector.sink`): with a floor of 0, a node whose fingertip had
# settled 0.1 mm into the cube (within tolerance) could push no more, and every push from
# it failed at its first step (docs/experiments/2026-12-15-cube-sunk-fingertips.md)
_SINK = 0.5
_HOLD_TOLS = 2.0  # an apart pair held by hold_apart sits this many contact tolerances apart
_HOLD_ITERS = 5  # Newton iterations a hold may take


_SWEEP_DEPTH = 8  # halvings of a step before a gap is called uncertain
# a held contact may dip this many contact tolerances between waypoints: above the -1 that
# `strat check` allows, so a step the bisection clears always passes the check
_HELD_FLOOR = -0.9


@dataclass(frozen=True)
class Projection:
    """The outcome of one projection.

    `active` is the active set actually reached, which may hold more contacts than the
    one asked for; `reason` says why an unconverged projection stopped.
    """

    q: np.ndarray
    converged: bool
    iterations: int
    residual: float
    active: tuple[int, ...]
    anchors: tuple[Anchor, ...]
    path: tuple[np.ndarray, ...] = ()
    reason: str = ""


class Projector:
    """Projects configurations onto h_A = 0 without passing through any surface.

    Args:
        geo: the geometry (its state is left at the last configuration evaluated).
        pairs: the task's pairs (contact/apart and stick flags are read here).
        contact_tol: a contact pair with phi at most this is active [m].
        offset: the gap at which an active contact is held [m], below contact_tol.
        lower, upper: (nq,) joint limits on qpos entries (-inf/inf where unlimited).
        winv: (nv,) inverse metric weights of the tangent coordinates.
    """

    def __init__(
        self,
        geo: Geometry,
        pairs: Sequence[PairSpec],
        *,
        contact_tol: float,
        offset: float,
        lower: np.ndarray,
        upper: np.ndarray,
        winv: np.ndarray,
    ):
        self.geo = geo
        self.sink = _SINK
        self.held_floor = _HELD_FLOOR
        self.contact = np.array([p.contact for p in pairs], dtype=bool)
        self.apart = ~self.contact
        self.stick = np.array([p.stick for p in pairs], dtype=bool)
        self.contact_tol = contact_tol
        self.offset = offset
        self.lower = lower
        self.upper = upper
        self._lower_tol, self._upper_tol = lower - 1e-9, upper + 1e-9
        self.limited = np.isfinite(lower) | np.isfinite(upper)
        self.winv = winv
        self.rejected = 0  # projections that did not converge, for the stats
        self.faults: dict[str, int] = {}  # ... by reason ("nan", "licq", "diverged", ...)
        self._any_stick = bool(np.any(self.stick))
        # (npairs, nv): how fast a point of either body of a pair can move per unit of
        # each coordinate [m], set by the space; a piece of a move dq changes a pair's
        # gap at most |dq| @ levers.T (`crossings`)
        self.levers: np.ndarray | None = None
        # (ngeom pairs, nv): the same bound geom pair by geom pair, tighter where a pair's
        # bodies hold several geoms (an arm's links)
        self.geom_levers: np.ndarray | None = None

    def with_offset(
        self, offset: float, *, sink: float | None = None, held_floor: float | None = None
    ) -> Projector:
        """A projector like this one (the same geometry, limits, weights and levers) that
        holds contacts at `offset`, with counts of its own; with `sink`, held contacts may
        end a step that many contact tolerances deep, and with `held_floor` dip to that
        many between waypoints (`crossings`), instead of `_SINK` and `_HELD_FLOOR`."""
        out = copy.copy(self)
        out.offset = offset
        out.sink = self.sink if sink is None else sink
        out.held_floor = self.held_floor if held_floor is None else held_floor
        out.rejected = 0
        out.faults = {}
        return out

    # ----------------------------------------------------------------- pieces
    def evaluate(self, q: np.ndarray) -> np.ndarray:
        """Place q and return a copy of every pair's phi."""
        self.geo.set_qpos(q)
        return self.geo.evaluate().copy()

    def clip(self, q: np.ndarray) -> np.ndarray:
        """q with limited coordinates clipped into their range (in place)."""
        # two ufuncs, not np.clip: the same values, without its dispatch at this size
        np.maximum(q, self.lower, out=q)
        np.minimum(q, self.upper, out=q)
        return q

    def within_limits(self, q: np.ndarray) -> bool:
        """Whether every limited coordinate is inside its range."""
        return bool((q >= self._lower_tol).all() and (q <= self._upper_tol).all())

    def advance(
        self,
        q: np.ndarray,
        phi: np.ndarray,
        dq: np.ndarray,
        active: set[int],
        *,
        avoid: np.ndarray | None = None,
        midpoint: bool = True,
    ) -> tuple[np.ndarray, np.ndarray, str]:
        """Move q by dq, shortening the step where an inactive pair would pass its surface.

        A contact pair that would cross zero is stopped near the held gap (it then joins
        the active set); an apart pair is stopped before it touches and the move fails.

        Args:
            avoid: (npairs,) bool, contact pairs treated as apart for this move (an
                approach that must not touch the object anywhere but where it aims).

        Returns:
            (q_new, phi_new, reason) with reason "" on success, else "apart" or "penetration".
        """
        geo, tol = self.geo, self.contact_tol
        apart = self.apart if avoid is None else self.apart | (avoid & ~self._mask(active))
        contact = self.contact & ~apart
        scale = 1.0
        # a surface may be crossed between the ends of a step (a corner, a turning body,
        # a thin body): such steps are swept continuously, as `strat check` checks them
        sweep = midpoint
        mid_bad = np.zeros(len(phi), dtype=bool)
        hit_contact = hit_apart = mid_bad
        phi_new = phi
        for _ in range(8):
            q_new = self.clip(geo.integrate(q, scale * dq))
            phi_new = self.evaluate(q_new)
            if sweep:
                mid_bad = self.crossings(q, phi, q_new, phi_new, self._mask(active), apart)
                if mid_bad.any():
                    scale *= 0.5
                    continue
            inactive = ~self._mask(active)
            # an inactive contact must not pass its surface; a held one (a make's Newton
            # step overshooting on a curved or faceted body) must not sink past tolerance
            hit_contact = contact & (
                (inactive & (phi_new < 0.0)) | (~inactive & (phi_new < -self.sink * tol))
            )
            hit_apart = apart & (phi_new <= tol)
            if not (hit_contact.any() or hit_apart.any()):
                return q_new, phi_new, ""
            # secant estimate of where the first crossing pair reaches its safe gap
            t = 1.0
            for i in np.flatnonzero(hit_contact | hit_apart):
                if not contact[i]:
                    target = 2.0 * tol
                elif inactive[i]:
                    target = self.offset
                else:
                    target = -0.25 * tol
                drop = phi[i] - phi_new[i]
                if drop > 1e-12:
                    t = min(t, max(0.0, (phi[i] - target) / drop))
                else:
                    t = 0.0
            if t <= 1e-6:
                break
            scale *= 0.98 * t
        # the remaining overlap is within tolerance for contact pairs; apart pairs fail
        if mid_bad.any():
            return q, phi, "apart" if (mid_bad & apart).any() else "penetration"
        if hit_apart.any():
            return q, phi, "apart"
        if np.any(phi_new[hit_contact] < -self.sink * tol):
            return q, phi, "penetration"
        return q_new, phi_new, ""

    def crossings(
        self,
        q0: np.ndarray,
        phi0: np.ndarray,
        q1: np.ndarray,
        phi1: np.ndarray,
        held: np.ndarray,
        apart: np.ndarray | None = None,
    ) -> np.ndarray:
        """(npairs,) bool: the pairs that pass their surface (an apart pair 0, a contact
        pair 0.6 tolerances deep) somewhere on the segment q0-q1, or that cannot be shown
        not to; all False when the segment is clear.

        Pairs not held: bisection with the lever bound. A piece [a, b] whose gaps at its
        ends are phi_a, phi_b keeps every gap above (phi_a + phi_b - rate (b - a)) / 2
        (rate = levers @ |dq|), so only pieces where that bound reaches the surface are
        split and evaluated. Held pairs alike, against a floor of `held_floor`
        tolerances: their gaps start near zero, so their pieces are split finer. Pairs
        already past their surface at an end are the caller's to judge. The pieces are
        evaluated for the geom pairs in doubt alone (`Geometry.geom_gaps_at`), leaving the
        geometry at q1."""
        return crossings(
            self.geo,
            self.levers,
            self.geom_levers,
            self.contact_tol,
            self.apart if apart is None else apart,
            q0,
            phi0,
            q1,
            phi1,
            held,
            self.held_floor,
        )

    def segment_clear(
        self, q0: np.ndarray, q1: np.ndarray, phi0: np.ndarray, held: Sequence[int]
    ) -> bool:
        """Whether no pair passes its surface between q0 and q1 (`crossings`). Leaves
        the geometry at q1."""
        phi1 = self.evaluate(q1)
        return not self.crossings(q0, phi0, q1, phi1, self._mask(held)).any()

    def _mask(self, active: set[int] | Sequence[int]) -> np.ndarray:
        m = np.zeros(len(self.contact), dtype=bool)
        if active:
            m[list(active)] = True
        return m

    def join(self, phi: np.ndarray, active: set[int], release: int | tuple[int, ...] = -1) -> None:
        """Add every contact pair whose gap has closed to the active set (relabel).

        `release` is a pair being broken (or several): it stays out while its gap is
        still opening.
        """
        closed = np.flatnonzero(self.contact & (phi <= self.contact_tol))
        out = (release,) if isinstance(release, int) else release
        active.update(c for c in closed.tolist() if c not in out)

    def record_anchors(self, active: set[int], anchors: tuple[Anchor, ...]) -> tuple[Anchor, ...]:
        """Anchors for sticking pairs in the active set that have none yet.

        The recorded point is the midpoint of the witness points, written in both body
        frames, so holding it pins the same material point of each body.
        """
        have = {a.pair for a in anchors}
        new = list(anchors)
        geo = self.geo
        for i in sorted(active):
            if self.stick[i] and i not in have:
                p1, p2, _ = geo.witness(i)
                mid = 0.5 * (p1 + p2)
                b1, b2 = int(geo.body1[i]), int(geo.body2[i])
                new.append(Anchor(i, geo.to_local(b1, mid), geo.to_local(b2, mid)))
        return tuple(a for a in new if a.pair in active)

    # ------------------------------------------------------------- projection
    def project(
        self,
        q0: np.ndarray,
        active: Sequence[int],
        anchors: tuple[Anchor, ...],
        cols: np.ndarray,
        *,
        step_cap: float = np.inf,
        max_iter: int = 30,
        tol: float = 1e-7,
        record: bool = False,
        phi0: np.ndarray | None = None,
        release: int | tuple[int, ...] = -1,
        pin_gap: bool = True,
        through: bool = False,
        winv: np.ndarray | None = None,
        hold_apart: bool = False,
    ) -> Projection:
        """Project q0 onto the stratum of `active` over the tangent columns `cols`.

        Each Newton step is the least W-norm correction -W^-1 J^T (J W^-1 J^T)^-1 h, capped
        at `step_cap` (weighted norm); a pair that closes on the way joins the set and the
        solve continues. With `record`, every iterate is kept as a path: a make move is
        such a capped, recorded projection.

        Args:
            q0: (nq,) start configuration.
            active: pairs to hold.
            anchors: sticking anchors held (pins replace the phi row of their pair).
            cols: tangent columns that may move (robot, plus object when it is free).
            step_cap: largest step per iteration in the weighted norm.
            max_iter: iteration cap.
            tol: residual tolerance, max |h| [m].
            record: keep the iterates.
            phi0: phi at q0 if already evaluated (the geometry must be at q0).
            release: a pair being broken: it does not rejoin the set while it opens.
            pin_gap: require every pinned pair's gap in [-sink * contact_tol, contact_tol]
                at the end.
            through: the iterates are no path (a target or a contact candidate): they may
                pass through surfaces; only the end must be free of penetration, and it is
                labelled there.
            winv: (nv,) inverse weights for this projection instead of the metric's (a
                push weighs the object's coordinates heavily, so the robot follows).
            hold_apart: with `through`, an end where a pair that must stay apart has
                closed is not refused at once: those pairs are held at a small gap
                (`_HOLD_TOLS` tolerances, a row each, as an active inequality) and the
                solve goes on, twice at most, `_HOLD_ITERS` iterations each. The
                correction that keeps a push's contact then slides the arm along an
                obstacle instead of into it.

        Returns:
            A Projection labelled by the active set reached.
        """
        q = q0.copy()
        phi = self.evaluate(q) if phi0 is None else phi0
        if not through and np.any(self.apart & (phi <= self.contact_tol)):
            return self._fail(q, 0, np.inf, active, anchors, "apart")
        A = set(active)
        if not through:
            self.join(phi, A, release)
        path: list[np.ndarray] = []
        winv = (self.winv if winv is None else winv)[cols]
        residual = np.inf
        held: list[int] = []  # apart pairs held at a small gap (hold_apart)
        limit = max_iter  # iterations; each hold adds a few
        holds = 0
        rank_at = 0  # the iteration that checks LICQ: the first, and the first after a hold
        for it in range(max_iter + 2 * _HOLD_ITERS + 1):
            rows = stack_rows(self.geo, tuple(sorted(A)), anchors, cols, self.offset)
            if held:
                rows = Rows(
                    np.concatenate([rows.h, phi[held] - _HOLD_TOLS * self.contact_tol]),
                    np.vstack([rows.J, *(self.geo.gradient(j)[cols] for j in held)]),
                )
            residual = float(np.max(np.abs(rows.h))) if len(rows.h) else 0.0
            if not np.isfinite(residual):
                return self._fail(q, it, residual, A, anchors, "nan")
            if residual < tol and through:
                closed = self.apart & (phi <= self.contact_tol)
                if np.any(closed):
                    if not hold_apart or holds == 2:
                        return self._fail(q, it, residual, A, anchors, "apart")
                    # hold them at a small gap (a row each) and solve on
                    held += np.flatnonzero(closed).tolist()
                    holds += 1
                    limit = max(limit, it + _HOLD_ITERS)
                    rank_at = it + 1
                    continue
                through = False  # the end: label it, and refuse it where it penetrates
                if np.any(self.contact & (phi < -self.sink * self.contact_tol)):
                    return self._fail(q, it, residual, A, anchors, "penetration")
                before = set(A)
                self.join(phi, A, release)
                if A != before:
                    continue  # contacts closed at the end: solve them too
            if residual < tol:
                # a pinned contact holds its points together, not its gap: the bodies may
                # still turn into each other about the pin, which no contact allows
                # (beyond the tolerance every held contact has, `sink`)
                for a in anchors if pin_gap else ():
                    if not -self.sink * self.contact_tol <= phi[a.pair] <= self.contact_tol:
                        return self._fail(q, it, residual, A, anchors, "pin gap")
                anchors = self.record_anchors(A, anchors)
                return Projection(q, True, it, residual, tuple(sorted(A)), anchors, tuple(path))
            if it >= limit:
                break
            if it == rank_at and (
                rows.J.shape[0] > len(cols) or licq_rank(rows.J * np.sqrt(winv)) < rows.J.shape[0]
            ):
                return self._fail(q, it, residual, A, anchors, "apart" if held else "licq")
            JW = rows.J * winv  # (k, c)
            try:
                y = np.linalg.solve(JW @ rows.J.T, rows.h)
            except np.linalg.LinAlgError:
                return self._fail(q, it, residual, A, anchors, "licq")
            step = -(JW.T @ y)  # (c,)
            norm = math.sqrt(float(step @ (step / winv)))
            if not np.isfinite(norm):
                return self._fail(q, it, residual, A, anchors, "licq")
            if norm > step_cap:
                step *= step_cap / norm
            dq = np.zeros(self.geo.model.nv)
            dq[cols] = step
            if through:
                q = self.clip(self.geo.integrate(q, dq))
                phi = self.evaluate(q)
                continue
            q, phi, reason = self.advance(q, phi, dq, A)
            if reason:
                return self._fail(q, it, residual, A, anchors, reason)
            self.join(phi, A, release)
            if self._any_stick:
                # a sticking contact that closes on the way is pinned from there on
                have = {a.pair for a in anchors}
                pinned = {i for i in A if self.stick[i] and i not in have}
                pinned = {i for i in pinned if phi[i] <= self.contact_tol}
                if pinned:
                    anchors = anchors + self.record_anchors(pinned, ())
            if record:
                path.append(q.copy())
        return self._fail(q, limit, residual, A, anchors, "diverged")

    def _fail(
        self,
        q: np.ndarray,
        it: int,
        residual: float,
        active: set[int] | Sequence[int],
        anchors: tuple[Anchor, ...],
        reason: str,
    ) -> Projection:
        self.rejected += 1
        self.faults[reason] = self.faults.get(reason, 0) + 1
        return Projection(q, False, it, residual, tuple(sorted(active)), anchors, (), reason)


def crossings(
    geo: Geometry,
    levers: np.ndarray | None,
    geom_levers: np.ndarray | None,
    contact_tol: float,
    apart: np.ndarray,
    q0: np.ndarray,
    phi0: np.ndarray,
    q1: np.ndarray,
    phi1: np.ndarray,
    held: np.ndarray,
    held_floor: float = _HELD_FLOOR,
) -> np.ndarray:
    """`Projector.crossings` on a geometry and a lever bound (None: the midpoint alone),
    tightened geom pair by geom pair by `geom_levers` where given; `apart` marks the pairs
    that must stay apart, `held_floor` [contact tolerances] how deep a held one may dip."""
    floor = np.where(apart, 0.0, -0.6 * contact_tol)
    floor[held & ~apart] = held_floor * contact_tol
    clear = (phi0 > floor) & (phi1 > floor)
    dq = geo.difference(q0, q1)
    none = np.zeros(len(phi0), dtype=bool)
    if levers is None:  # no bound: the midpoint alone
        pairs = np.flatnonzero(clear)
        gps, owner = geo.geom_pair_of(pairs)
        bad = geo.geom_gaps_at(geo.integrate(q0, 0.5 * dq), gps) <= floor[pairs[owner]]
        out = none.copy()
        out[pairs[owner[bad]]] = True
        return out
    rate = levers @ np.abs(dq)
    doubt = np.flatnonzero(clear & (0.5 * (phi0 + phi1 - rate) <= floor))
    if len(doubt):
        # down to the geom pairs: the geometry is at q1 (the caller evaluated it), so
        # its per-geom-pair gaps there are known; at q0 the pair's gap bounds them all
        gps, owner = geo.geom_pair_of(doubt)
        pair = doubt[owner]
        r = rate[pair] if geom_levers is None else geom_levers[gps] @ np.abs(dq)
        pa, pb, f = phi0[pair], geo.phi_gp[gps], floor[pair]
        keep = 0.5 * (pa + pb - r) <= f
        gps, pair, pa, pb, r, f = gps[keep], pair[keep], pa[keep], pb[keep], r[keep], f[keep]
        # a piece carries only the geom pairs still in doubt on it, as positions into
        # these lists; plain floats and lists: a piece holds a few geom pairs, where
        # numpy's per-call cost dominates
        gl, pl, rl, fl = gps.tolist(), pair.tolist(), r.tolist(), f.tolist()
        gaps = geo.sweeper(q0, dq)
        stack = [(0.0, 1.0, list(range(len(gl))), pa.tolist(), pb.tolist(), 0)]
        while stack:
            a, b, idx, ga, gb, depth = stack.pop()
            w = b - a
            need = [j for j, k in enumerate(idx) if ga[j] + gb[j] - rl[k] * w <= 2.0 * fl[k]]
            if not need:
                continue
            if len(need) < len(idx):
                idx = [idx[j] for j in need]
                ga = [ga[j] for j in need]
                gb = [gb[j] for j in need]
            if depth == _SWEEP_DEPTH:
                out = none.copy()
                out[[pl[k] for k in idx]] = True
                return out
            mid = 0.5 * (a + b)
            gm = gaps(mid, [gl[k] for k in idx])
            bad = [pl[k] for g, k in zip(gm, idx, strict=True) if g <= fl[k]]
            if bad:
                out = none.copy()
                out[bad] = True
                return out
            stack.append((mid, b, idx, gm, gb, depth + 1))
            stack.append((a, mid, idx, ga, gm, depth + 1))
    return none
