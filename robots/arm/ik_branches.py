"""Closed-form IK branches to solutions: joint-limit mapping, extra turns, FK verification, merging.

The array steps of :mod:`robots.arm.ik` between a solver's raw branches and the verified
solutions (steps 2 and 3 of its pipeline): each branch's representative modulo 2 pi within the
limits (:func:`wrap_to_limits`, optionally the principal one, :func:`principal_values`), one copy
per extra turn of a joint spanning more than 2 pi (:func:`expand_turns` for batches,
:func:`turn_copies` for the few rows of one pose), FK through the model's chain with its joint
placements folded in (:class:`KinematicChain`, :func:`chain_fk`), pose errors
(:func:`pose_errors`) and the merge of near-duplicates (:func:`dedup_order`).
"""

from __future__ import annotations

import itertools
import math
import weakref
from dataclasses import dataclass, field
from typing import cast

import numpy as np
from numpy.typing import NDArray

from robots.arm.model import ArmModel

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = [
    "KinematicChain",
    "chain_fk",
    "dedup_order",
    "expand_turns",
    "kinematic_chain",
    "pose_errors",
    "principal_values",
    "turn_copies",
    "wrap_into_limits",
    "wrap_to_limits",
]

_TWO_PI = 2.0 * math.pi


def principal_values(rows: FloatArray, lower: FloatArray, upper: FloatArray) -> FloatArray:
    """Each value's representative modulo 2 pi nearest to 0 where that lies within the limits, else
    the value itself (rows come from :func:`wrap_to_limits`, so they are within the limits)."""
    near = rows - _TWO_PI * np.round(rows / _TWO_PI)
    inside = (near >= lower - 1e-9) & (near <= upper + 1e-9)
    return np.where(inside, np.minimum(np.maximum(near, lower), upper), rows)


def wrap_to_limits(
    Q: FloatArray, lower: FloatArray, upper: FloatArray, span: FloatArray | None = None
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Each row's smallest representative modulo 2 pi that is >= lower, and which rows have one <= upper.

    NaN rows stay NaN (and are not ok); rows not ok are returned too, for the caller to drop.
    ``span`` is ``upper - lower + 1e-9`` when the caller has it precomputed.
    """
    rel = np.mod(Q - lower, _TWO_PI)
    # A value a hair below ``lower`` (modulo 2 pi) wraps to almost lower + 2 pi: keep it at lower.
    np.subtract(rel, _TWO_PI, out=rel, where=rel > _TWO_PI - 1e-9)
    # logical_and.reduce is ndarray.all without its Python-level wrapper.
    ok = cast(NDArray[np.bool_], np.logical_and.reduce(rel <= (upper - lower + 1e-9 if span is None else span), axis=1))
    # minimum(maximum()) is np.clip without its Python-level dispatch (a few us per call).
    return np.minimum(np.maximum(rel + lower, lower), upper), ok


def wrap_into_limits(Q: FloatArray, idx: IntArray, lower: FloatArray, upper: FloatArray) -> tuple[FloatArray, IntArray]:
    """The rows of ``Q`` that fit the limits (:func:`wrap_to_limits`), with their pose index ``idx``."""
    rows, ok = wrap_to_limits(Q, lower, upper)
    return rows[ok], idx[ok]


def expand_turns(
    rows: FloatArray, ids: IntArray, upper: FloatArray, lower: FloatArray, *extra: FloatArray
) -> tuple[FloatArray, IntArray, list[FloatArray]]:
    """One copy ``q + 2 pi k`` of each row per admissible extra turn of joints spanning > 2 pi.

    ``extra`` arrays (one value per row) are repeated along with the rows.
    """
    carried = list(extra)
    for j in range(rows.shape[1]):
        if upper[j] - lower[j] < _TWO_PI - 1e-12 or rows.shape[0] == 0:
            continue
        turns = np.floor((upper[j] + 1e-9 - rows[:, j]) / _TWO_PI).astype(np.int64) + 1
        if np.all(turns == 1):
            continue
        reps = np.repeat(np.arange(rows.shape[0]), turns)
        offsets = np.arange(reps.shape[0]) - np.repeat(np.cumsum(turns) - turns, turns)
        rows = rows[reps].copy()
        rows[:, j] = np.minimum(rows[:, j] + _TWO_PI * offsets, upper[j])
        ids = ids[reps]
        carried = [c[reps] for c in carried]
    return rows, ids, carried


def pose_errors(got: FloatArray, want: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Position (m) and rotation angle (rad) errors of poses ``got`` (N, 4, 4) against ``want``.

    ``want`` is (N, 4, 4) or one (4, 4) pose.  The angle comes from the chordal distance,
    ``|Ra - Rb|_F = 2 sqrt(2) sin(angle / 2)``: precise near 0, where the tolerances act, and
    a handful of numpy calls (trace and skew-part formulas cost twice as many).
    """
    d = got[:, :3, :] - want[..., :3, :]  # (N, 3, 4): rotation columns, then position
    d *= d
    pos = np.sqrt(np.add.reduce(d[:, :, 3], axis=1))
    chord = np.sqrt(np.add.reduce(d[:, :, :3], axis=(1, 2)) / 8.0)
    return pos, 2.0 * np.arcsin(np.minimum(chord, 1.0))


@dataclass(frozen=True, eq=False)
class KinematicChain:
    """Per-model constants of the verification and turn steps, derived once per model.

    The model's kinematic chain (:meth:`ArmModel.joint_frames_batch`: joint placement ``P_i``
    then Rodrigues' rotation ``I + sin q K_i + (1 - cos q) K_i^2`` about the joint axis) with
    the placement folded in, joint ``i`` being ``P_i + sin q (P_i K_i) + (1 - cos q) (P_i K_i^2)``
    (the TCP folded into the last joint the same way): FK of N rows is three broadcasts and
    ``dof - 1`` batched 4 x 4 products instead of about ten numpy calls per joint.  Agrees with
    ``fk_batch`` to rounding (tested).  Models are frozen (``with_limits`` returns a copy), so
    the constants stay valid; like the solver cache they are keyed weakly by the model.
    """

    fixed: FloatArray
    """(dof, 4, 4) joint placements ``P_i`` (the last one times the TCP)."""
    sin_term: FloatArray
    """(dof, 4, 4) ``P_i K_i`` (the last one times the TCP)."""
    cos_term: FloatArray
    """(dof, 4, 4) ``P_i K_i^2`` (the last one times the TCP)."""
    span: FloatArray
    """``upper - lower + 1e-9``, the test of :func:`wrap_to_limits`."""
    wide: IntArray
    """Joints spanning at least 2 pi, those :func:`expand_turns` copies."""
    wide_slack: FloatArray
    """Upper limits of the ``wide`` joints plus the 1e-9 slack of :func:`expand_turns`."""
    turn_patterns: dict[tuple[float, ...], list[tuple[float, ...]]] = field(default_factory=dict)
    """Cache of :func:`_turn_pattern` by extra-turn counts of the wide joints (a few keys per arm)."""


_CHAINS: weakref.WeakKeyDictionary[ArmModel, KinematicChain] = weakref.WeakKeyDictionary()


def kinematic_chain(model: ArmModel) -> KinematicChain:
    chain = _CHAINS.get(model)
    if chain is None:
        k = np.zeros((model.dof, 4, 4))
        for i, (ax, ay, az) in enumerate(model.joint_axes.tolist()):
            k[i, :3, :3] = [[0.0, -az, ay], [az, 0.0, -ax], [-ay, ax, 0.0]]
        fixed = np.array(model.joint_placements, dtype=np.float64)
        sin_term, cos_term = fixed @ k, fixed @ k @ k
        for term in (fixed, sin_term, cos_term):
            term[-1] = term[-1] @ model.tcp_in_last_joint
        wide = np.flatnonzero(model.upper - model.lower >= _TWO_PI - 1e-12).astype(np.int64)
        span = model.upper - model.lower + 1e-9
        chain = KinematicChain(fixed, sin_term, cos_term, span, wide, model.upper[wide] + 1e-9)
        _CHAINS[model] = chain
    return chain


def chain_fk(chain: KinematicChain, rows: FloatArray) -> FloatArray:
    """TCP poses (N, 4, 4) of ``rows`` (N, dof) through the model's chain (:class:`KinematicChain`)."""
    sin = np.sin(rows)[:, :, None, None]
    vers = (1.0 - np.cos(rows))[:, :, None, None]
    joints = chain.fixed + sin * chain.sin_term + vers * chain.cos_term  # (N, dof, 4, 4)
    acc = joints[:, 0]
    for i in range(1, rows.shape[1]):
        acc = acc @ joints[:, i]
    return np.asarray(acc, dtype=np.float64)


def turn_copies(rows: FloatArray, chain: KinematicChain, upper: FloatArray) -> tuple[FloatArray, list[int]] | None:
    """:func:`expand_turns` for the few rows of one pose, or None when no row has an extra turn.

    The same copies in the same order (rows in order; of a row's copies, the earlier wide joint's
    turn varies slowest), built by one gather and one broadcast instead of a loop of numpy calls
    per joint; the turn patterns of each combination of extra-turn counts are cached on the
    chain.  Returns the rows and the source row of each.
    """
    counts = np.floor((chain.wide_slack - rows[:, chain.wide]) / _TWO_PI).tolist()
    if not any(map(any, counts)):
        return None
    src: list[int] = []
    turns: list[tuple[float, ...]] = []
    patterns = chain.turn_patterns
    for r, extra in enumerate(counts):
        key = tuple(extra)
        shifts = patterns.get(key)
        if shifts is None:
            shifts = patterns[key] = _turn_pattern(chain, rows.shape[1], key)
        src.extend([r] * len(shifts))
        turns.extend(shifts)
    # Columns without a turn get + 0 and min(q, upper) = q: the rows are within the limits.
    return np.minimum(rows[src] + np.array(turns), upper), src


def _turn_pattern(chain: KinematicChain, dof: int, counts: tuple[float, ...]) -> list[tuple[float, ...]]:
    """The shifts ``2 pi k`` (one per joint) of every combination of 0..count turns of the wide joints."""
    out = []
    for ks in itertools.product(*(range(int(n) + 1) for n in counts)):
        shift = [0.0] * dof
        for j, k in zip(chain.wide.tolist(), ks, strict=True):
            shift[j] = _TWO_PI * k
        out.append(tuple(shift))
    return out


_SMALL_DEDUP = 64
"""Up to this many solutions the single-pose merge sorts in Python (cheaper than lexsort and gathers)."""


def dedup_order(rows: FloatArray, distance: float) -> list[int] | IntArray:
    """Indices of the rows kept by the batch path's merge, in its order (lexicographic in the rounded rows).

    The rounded rows compare as floats (integral, exact); Python's stable sort of them keeps,
    like ``lexsort``, the first of equal keys in row order.
    """
    key = np.round(rows / distance)
    if rows.shape[0] <= _SMALL_DEDUP:
        keys = key.tolist()
        order = sorted(range(len(keys)), key=keys.__getitem__)
        return [order[0]] + [b for a, b in itertools.pairwise(order) if keys[a] != keys[b]]
    order_a = np.lexsort(key.T[::-1])
    first = np.ones(rows.shape[0], dtype=bool)
    first[1:] = np.any(key[order_a[1:]] != key[order_a[:-1]], axis=1)
    return np.asarray(order_a[first], dtype=np.int64)
