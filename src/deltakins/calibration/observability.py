"""Which parameters tool positions determine, how well, and which poses determine them best.

* :func:`analyse`: the SVD of the scaled identification Jacobian (parameters in the
  natural units of :func:`params.scales`): singular values, numerical rank, condition
  number, the null space.
* :func:`merge`: the parameters to fix so that the rest are identifiable: for a null
  space N (33 x k), a set S of k parameters with N[S] invertible; fixing them removes
  every unidentifiable direction, and each fixed parameter is *merged* into the free
  ones its null vector moves (an error in it shows up in those).  S is chosen greedily
  along a preference list (platform joint first: of a base joint and a platform joint
  only their difference is observable, and the base joint also carries the axis).
* :func:`indices`: the observability indices of Borm & Menq (O1, the geometric mean of
  the singular values over sqrt(poses)), Driels & Pathre (O2, 1/condition number),
  Nahvi & Hollerbach (O3, the smallest singular value; O4, sigma_min^2 / sigma_max).
* :func:`select_poses`: N poses out of candidates that maximise O1 (D-optimal: the
  determinant of J^T J), greedily by rank-three updates, then improved by exchanges.
"""
from __future__ import annotations

import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import params as P
from ..records import record

#: singular values below this fraction of the largest are zero (structural: rounding
#: leaves them ~1e-16; the weakest identifiable direction of a good data set is ~1e-3)
RANK_TOL = 1e-9

#: fix these first when the null space needs a parameter fixed (per chain, in order)
PREFERENCE = ("platform_height", "platform_angle", "platform_radius", "base_height",
              "base_angle", "base_radius", "axis_yaw", "axis_tilt", "theta_offset", "l2", "l1")


@record
class Analysis:
    """The scaled identification Jacobian's singular values, rank and null space."""
    singular_values: np.ndarray   # descending, of the scaled Jacobian
    rank: int
    cond: float                   # sigma_max / sigma_min over the rank (inf if rank 0)
    null: np.ndarray              # (n_params, n_params - rank), scaled coordinates
    Vt: np.ndarray                # right singular vectors (rows), scaled coordinates


def analyse(J: np.ndarray, scale: np.ndarray, tol: float = RANK_TOL) -> Analysis:
    """SVD of J (rows: residuals, columns: parameters in native units) times ``scale``."""
    Js = np.asarray(J, dtype=float).reshape(-1, len(scale)) * scale
    if Js.shape[0] > Js.shape[1]:  # the same singular values and V from the R of a QR
        Js = np.linalg.qr(Js, mode="r")
    _, s, Vt = np.linalg.svd(Js, full_matrices=True)
    s_full = np.zeros(len(scale))
    s_full[:len(s)] = s
    rank = int((s_full > tol * s_full[0]).sum()) if s_full[0] > 0 else 0
    cond = float(s_full[0] / s_full[rank - 1]) if rank else math.inf
    return Analysis(s_full, rank, cond, Vt[rank:].T, Vt)


@record
class Merge:
    """Which parameters are fixed, and the free ones each is merged into."""
    fixed: List[int]                          # parameter indices fixed (kept at start)
    into: Dict[int, List[Tuple[int, float]]]  # fixed -> [(free index, coefficient)]


def merge(null: np.ndarray, scale: np.ndarray,
          preference: Sequence[str] = PREFERENCE) -> Merge:
    """Parameters to fix for a null space (scaled coordinates); see the module doc.

    ``into[k]``: the free parameters an error e in parameter k is indistinguishable
    from, as (index, c): the model with q_k + e equals the one with q_j + c e (native
    units)."""
    k = null.shape[1]
    if k == 0:
        return Merge([], {})
    order = [P.index(f, i) for f in preference for i in range(3)]
    order += [j for j in range(P.N_PARAMS) if j not in order]
    chosen: List[int] = []
    for j in order:
        trial = chosen + [j]
        if np.linalg.matrix_rank(null[trial], tol=1e-8) == len(trial):
            chosen = trial
            if len(chosen) == k:
                break
    if len(chosen) < k:  # cannot happen for an orthonormal null basis; be safe
        raise RuntimeError("could not find parameters spanning the null space")
    # a basis of the null space with N'[chosen] = I, in native units
    Nn = null @ np.linalg.inv(null[chosen])
    Nn = Nn * scale[:, None] / scale[chosen][None, :]
    into = {}
    for col, j in enumerate(chosen):
        v = Nn[:, col]
        into[j] = [(m, float(-v[m])) for m in range(P.N_PARAMS)
                   if m not in chosen and abs(v[m]) > 1e-9]
    return Merge(chosen, into)


def indices(singular_values: np.ndarray, n_poses: int) -> Dict[str, float]:
    """O1..O4 of the nonzero singular values (see the module doc)."""
    s = np.asarray(singular_values, dtype=float)
    s = s[s > 0]
    if len(s) == 0 or n_poses <= 0:
        return {"O1": 0.0, "O2": 0.0, "O3": 0.0, "O4": 0.0}
    return {"O1": float(np.exp(np.mean(np.log(s))) / math.sqrt(n_poses)),
            "O2": float(s[-1] / s[0]), "O3": float(s[-1]), "O4": float(s[-1] ** 2 / s[0])}


def _logdet_gain(Jc: np.ndarray, Minv: np.ndarray) -> np.ndarray:
    """log det(I + Jc M^-1 Jc^T) for each candidate's (3, m) block."""
    S = np.matmul(Jc @ Minv, Jc.transpose(0, 2, 1)) + np.eye(3)
    sign, logdet = np.linalg.slogdet(S)
    return np.where(sign > 0, logdet, -np.inf)


def select_poses(Jc: np.ndarray, n: int, *, first: Optional[Sequence[int]] = None,
                 exchanges: int = 2) -> List[int]:
    """Indices of n candidates (Jc: (C, 3, m) scaled Jacobian blocks, full column rank
    over all candidates) that maximise det(J^T J): greedy D-optimal selection (a small
    ridge keeps the first steps defined), then ``exchanges`` passes of Fedorov-style
    swaps, each swap replacing a chosen pose by the candidate that raises the
    determinant most."""
    C, _, m = Jc.shape
    if n > C:
        raise ValueError(f"{n} poses asked for, {C} candidates")
    ridge = 1e-6 * float(np.einsum("nap,nap->", Jc, Jc)) / C
    chosen = list(first or [])
    M = ridge * np.eye(m) + np.einsum("nap,naq->pq", Jc[chosen], Jc[chosen])
    while len(chosen) < n:
        gain = _logdet_gain(Jc, np.linalg.inv(M))
        gain[chosen] = -np.inf
        k = int(np.argmax(gain))
        chosen.append(k)
        M += Jc[k].T @ Jc[k]
    M -= ridge * np.eye(m)
    for _ in range(exchanges):
        improved = False
        for pos in range(len(chosen)):
            k = chosen[pos]
            Mk = M - Jc[k].T @ Jc[k]
            sign, base = np.linalg.slogdet(Mk + 1e-12 * np.eye(m))
            if sign <= 0:
                continue
            gain = _logdet_gain(Jc, np.linalg.inv(Mk + 1e-12 * np.eye(m)))
            gain[chosen] = -np.inf
            gain[k] = _logdet_gain(Jc[k:k + 1], np.linalg.inv(Mk + 1e-12 * np.eye(m)))[0]
            best = int(np.argmax(gain))
            if best != k and gain[best] > gain[k] + 1e-9:
                chosen[pos] = best
                M = Mk + Jc[best].T @ Jc[best]
                improved = True
        if not improved:
            break
    return chosen
