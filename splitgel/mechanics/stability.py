"""Stability of static equilibria: the lowest eigenvalues of the drained tangent.

At a converged state the drained stiffness (at fixed mu and T) is the tangent ``K`` of
:meth:`GelMechanics.tangent` on the unconstrained dofs.  The state is stable while

    K phi = lambda M phi

has only positive eigenvalues, ``M`` the L2 (consistent) mass matrix of the displacement
basis: with ``M`` the eigenvalues approximate those of the continuous operator (a
modulus over a length squared, in kT_ref/nu per mesh length^2) and do not scale with the
number of elements, as eigenvalues of ``K`` alone would.

The eigenvalues are found by shift-invert Lanczos (scipy ``eigsh``), which converges to
those nearest the shift.  They are the lowest when the shift lies below the spectrum,
which is checked by the inertia of ``K - sigma M`` (Sylvester: the signs of the pivots of
a symmetric LDL^T-like factorisation); the same count at a shift just below zero is the
number of negative eigenvalues.  Above :data:`LOBPCG_FROM` free dofs (or on request) the
lowest eigenpairs come from LOBPCG first (:func:`lobpcg_lowest`), preconditioned by
smoothed-aggregation AMG built on the SPD surrogate ``K + sigma M``: no factorisation of
the 3-D tangent, whose fill grows faster than the mesh.  LOBPCG gives no inertia, so its
negative count is that of the computed eigenvalues (exact while fewer than ``modes`` are
negative).
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import skfem
from skfem.helpers import dot

log = logging.getLogger(__name__)


def mass_matrix(mech):
    """Consistent L2 mass matrix of the displacement dofs (axisymmetric: weighted by R)."""
    axi = mech.kind == "axisymmetric"

    @skfem.BilinearForm
    def mass(u, v, w):
        m = dot(u, v)
        return m * w.x[0] if axi else m

    return mass.assemble(mech.basis).tocsr()


def negative_count(A):
    """Eigenvalues below zero of the symmetric sparse ``A`` (Sylvester's law of inertia), or None.

    SuperLU in symmetric mode with diagonal pivots factorises ``A = L U`` with ``U = D L^T``;
    the signs of ``diag(U)`` are those of ``D``.  If SuperLU had to pivot off the diagonal
    (``perm_r != perm_c``) that no longer holds and None is returned.
    """
    try:
        lu = spla.splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
    except RuntimeError:  # an exactly singular pivot
        return None
    if not np.array_equal(lu.perm_r, lu.perm_c):
        return None
    return int(np.sum(lu.U.diagonal() < 0))


def _dense(Kf, Mf, k):
    import scipy.linalg as sla

    w, v = sla.eigh(Kf.toarray(), Mf.toarray(), subset_by_index=[0, k - 1])
    return w, v


#: free dofs from which :func:`lowest_eigenvalues` tries LOBPCG first (shift-invert below, and
#: wherever LOBPCG does not converge).  Measured on Q2 cubes (loaded 2-core machine): 14.7k dofs,
#: shift-invert 30 s / 705 MB, LOBPCG 70-97 s / 489 MB; 46.9k dofs, shift-invert 348 s / 2.9 GB,
#: LOBPCG not converged in 4 x 400 iterations (the AMG of a Q2 tangent is a weak preconditioner).
#: So LOBPCG is for meshes whose factorisation does not fit in memory.
LOBPCG_FROM = 150000


def lobpcg_lowest(K, M, free, k, near_nullspace=None, blocksize=3, tol=1e-6, maxiter=400, seed=0, passes=4):
    """The ``k`` lowest eigenpairs of ``K phi = lambda M phi`` on the free dofs, by AMG-preconditioned LOBPCG.

    ``K`` may be indefinite (the point of a stability check).  The preconditioner is a
    V-cycle of smoothed-aggregation AMG on the surrogate ``K + sigma M`` of all dofs (its
    constrained rows are identity rows, so nodal blocks stay whole and the rigid-body
    modes stay its near-null space), applied to a free-dof vector padded with zeros and
    restricted again.  The surrogate is SPD once ``sigma`` exceeds ``-lambda_min``:
    ``sigma`` starts at a tenth of the eigenvalue scale (median of diag K / diag M) and,
    while a pass finds eigenvalues below ``-sigma / 2`` or does not converge, the next
    pass takes ``sigma = 0.1 scale - 2 lambda_min`` and the vectors found so far.  A pass
    has converged when every relative residual ``|K v - lambda M v| / (|K v| + |lambda|
    |M v|)`` is below ``tol``.

    Returns
    -------
    values : ndarray (k,), ascending
    vectors : ndarray (nfree, k)

    Raises
    ------
    RuntimeError
        No pass converged.
    """
    import warnings

    import pyamg  # a hard dependency (the scalable mechanics solver)

    idx = np.flatnonzero(free)
    K, M = sp.csr_matrix(K), sp.csr_matrix(M)
    Kf, Mf = K[idx][:, idx], M[idx][:, idx]
    n, N = len(idx), K.shape[0]
    X = np.random.default_rng(seed).standard_normal((n, k + 4))
    scale = float(np.median(np.abs(Kf.diagonal()) / Mf.diagonal()))
    sigma = 0.1 * scale
    B = None if near_nullspace is None else np.asarray(near_nullspace, float)
    worst = np.inf
    for _ in range(passes):
        # the constrained rows of K are identity rows; M's there are masked out of the surrogate
        A = K + sigma * sp.diags(free.astype(float)) @ M @ sp.diags(free.astype(float))
        if blocksize > 1 and N % blocksize == 0:
            A = A.tobsr(blocksize=(blocksize, blocksize))
        ml = pyamg.smoothed_aggregation_solver(A, B=B, symmetry="symmetric")

        def precondition(x, ml=ml):
            x = np.asarray(x)
            full = np.zeros((N,) + x.shape[1:])
            full[idx] = x
            if full.ndim == 1:
                return ml.solve(full, maxiter=1, cycle="V", tol=1e-30)[idx]
            return np.column_stack([ml.solve(c, maxiter=1, cycle="V", tol=1e-30) for c in full.T])[idx]

        P = spla.LinearOperator((n, n), matvec=precondition, matmat=precondition, dtype=float)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # convergence is judged below, on the residuals
            w, v = spla.lobpcg(Kf, X, B=Mf, M=P, largest=False, tol=1e-4 * tol * scale, maxiter=maxiter)
        order = np.argsort(w)
        w, v = w[order], v[:, order]
        Kv, Mv = Kf @ v, Mf @ v
        size = np.linalg.norm(Kv, axis=0) + np.abs(w) * np.linalg.norm(Mv, axis=0)
        res = np.linalg.norm(Kv - Mv * w, axis=0) / size
        worst = float(res[:k].max())
        log.debug("LOBPCG pass: sigma %.3g, lambda %s, worst relative residual %.2g", sigma, w[:k], worst)
        if worst <= tol and w[0] > -0.5 * sigma:
            return w[:k], v[:, :k]
        X, sigma = v, max(sigma, 0.1 * scale - 2.0 * float(w[0]))
    if worst <= tol:
        return w[:k], v[:, :k]
    raise RuntimeError(f"LOBPCG did not converge in {passes} passes (relative residual {worst:.2g})")


def lowest_eigenvalues(K, M, free, modes=3, max_shifts=40, method="auto", near_nullspace=None):
    """The ``modes`` lowest eigenvalues of ``K phi = lambda M phi`` on the free dofs.

    Shift-invert Lanczos converges to the eigenvalues nearest the shift ``sigma``; they
    are the lowest when ``sigma`` lies below all of them, i.e. when ``K - sigma M`` has no
    negative eigenvalue (checked by its inertia, :func:`negative_count`).  ``sigma``
    starts just below zero and is doubled downwards until that holds.

    Parameters
    ----------
    K, M : sparse matrices (ndofs, ndofs)
    free : ndarray of bool
    modes : int
    max_shifts : int
    method : {"auto", "shift-invert", "lobpcg"}
        ``"auto"``: LOBPCG from :data:`LOBPCG_FROM` free dofs on.
    near_nullspace : ndarray (ndofs, nmodes), optional
        Rigid-body modes for LOBPCG's AMG preconditioner (restricted to the free dofs here).

    Returns
    -------
    values : ndarray (modes,)
        Ascending.
    vectors : ndarray (ndofs, modes)
        Mode shapes (zero at constrained dofs), M-normalised.
    negative : int or None
        Number of negative eigenvalues (None if the inertia could not be read).
    """
    idx = np.flatnonzero(free)
    Kf = sp.csc_matrix(K)[idx][:, idx]
    Mf = sp.csc_matrix(M)[idx][:, idx]
    n = len(idx)
    k = int(min(modes, n))
    if method == "lobpcg" or (method == "auto" and n >= LOBPCG_FROM):
        try:
            w, v = lobpcg_lowest(K, M, np.asarray(free, bool), k, near_nullspace=near_nullspace)
        except RuntimeError as exc:
            if method == "lobpcg":
                raise
            log.warning("%s; shift-invert instead", exc)
        else:
            vec = np.zeros((K.shape[0], len(w)))
            vec[idx] = v
            return w, vec, int(np.sum(w < 0))
    # scale of the eigenvalues: diag(K)/diag(M); the first shift keeps K - sigma M regular at a fold
    scale = float(np.median(np.abs(Kf.diagonal()) / Mf.diagonal()))
    sigma = -1e-8 * scale
    negative = negative_count(Kf - sigma * Mf)
    if n <= k + 1:
        # too small for Lanczos (a one-element box has a dozen free dofs at most)
        w, v = _dense(Kf, Mf, k)
    else:
        below = negative
        step = 1e-3 * scale
        for _ in range(max_shifts):
            if below == 0:
                break
            sigma = -step
            step *= 2.0
            below = negative_count(Kf - sigma * Mf)
        if below != 0:
            log.warning("no shift below the lowest eigenvalue found (inertia %s): dense eigensolver", below)
            w, v = _dense(Kf, Mf, k)
        else:
            # a symmetric mesh has repeated eigenvalues, of which single-vector Lanczos may return
            # one copy and the next eigenvalue instead of the other (the 3^3 box's third mode came
            # out 2.7 % high in one CI run of ten): ask for a few more and keep the lowest; a
            # fixed start vector makes the monitor's numbers the same in every run (and resume)
            extra = min(n - 1, k + 3)
            v0 = np.random.default_rng(0).standard_normal(n)
            w, v = spla.eigsh(Kf, k=extra, M=Mf, sigma=sigma, which="LM", v0=v0)
            order = np.argsort(w)[:k]
            w, v = w[order], v[:, order]
    vec = np.zeros((K.shape[0], len(w)))
    vec[idx] = v
    return w, vec, negative


def mode_region(basis, mode, names=None, boundaries=None) -> dict:
    """Where a mode shape lives: its peak and the bounding box of where it is above half its peak.

    Parameters
    ----------
    basis : skfem.CellBasis
        The vector displacement basis the mode is a dof vector of.
    mode : ndarray (ndofs,)
    names, boundaries : optional
        Boundary names and the mesh's ``boundaries``: the region also lists the named
        boundaries that carry nodes within the half-peak set.

    Returns
    -------
    dict
        ``peak`` (coordinates of the node of largest |phi|), ``box`` ([lo, hi] of the nodes
        with |phi| >= half the peak) and ``boundaries`` (names touching that set).
    """
    dim = basis.mesh.dim()
    x = basis.doflocs  # (dim, ndofs): the location of each scalar dof
    mag = np.abs(np.asarray(mode, float))
    # the vector dofs are interleaved (location j carries dofs dim j ... dim j + dim - 1):
    # the length of the vector at each location
    comp = np.sqrt(sum(mag[k::dim] ** 2 for k in range(dim)))
    pts = x[:, ::dim]
    i = int(np.argmax(comp))
    big = comp >= 0.5 * comp[i]
    out = {"peak": pts[:, i].tolist(), "box": [pts[:, big].min(axis=1).tolist(), pts[:, big].max(axis=1).tolist()],
           "boundaries": []}
    if boundaries:
        close = set(np.flatnonzero(big))
        for name in names or sorted(boundaries):
            fdofs = basis.get_dofs(np.asarray(boundaries[name])).flatten()
            if close & set((np.asarray(fdofs) // dim).tolist()):
                out["boundaries"].append(name)
    return out


def describe_region(region: dict) -> str:
    """One line for a log or a message: ``peak near (x, y, z), half-peak box ..., on top, xmax``."""
    def fmt(v):
        return "(" + ", ".join(f"{c:.3g}" for c in v) + ")"

    text = f"mode peaks at {fmt(region['peak'])}, above half its peak within {fmt(region['box'][0])}-" \
           f"{fmt(region['box'][1])}"
    if region.get("boundaries"):
        text += f", touching {', '.join(region['boundaries'])}"
    return text


class StabilityMonitor:
    """``lambda_min`` at the converged points of a static path (``stability.*`` keys).

    Parameters
    ----------
    mech : GelMechanics
    every : int
        Compute at every ``every``-th point (the first included).
    modes : int
        Eigenvalues computed per point.

    A loss of stability is logged and recorded in :attr:`losses`.
    """

    def __init__(self, mech, every=1, modes=3):
        self.mech, self.every, self.modes = mech, int(every), int(modes)
        self.M = mass_matrix(mech)
        self.count = 0
        #: (lambda_min, value, dparam_ds, negative count) of the last computed point
        self.last = None
        self.losses = []
        #: negative eigenvalues at the last computed point (None: inertia not available)
        self.negative = None
        #: the critical mode shape (ndofs,) at this point, None where not computed
        self.mode = None

    def __call__(self, u, mu, T, value=None, dparam_ds=None):
        """``lambda_min`` at this point, or None where not computed (every ``every``-th point)."""
        i = self.count
        self.count += 1
        self.mode = None
        if i % self.every:
            return None
        K = self.mech.tangent(u, mu, T)
        big = int(np.sum(self.mech.free)) >= LOBPCG_FROM
        w, vec, neg = lowest_eigenvalues(K, self.M, self.mech.free, self.modes,
                                         near_nullspace=self.mech._rigid_modes(u) if big else None)
        lam = float(w[0])
        # the critical mode (of lambda_min), scaled to a largest component of 1 for viewing
        m = vec[:, 0]
        self.mode = m / max(float(np.max(np.abs(m))), 1e-300)
        # an eigenvalue crossed zero where the inertia changed (or, without it, the sign of lambda_min)
        key = neg if neg is not None else int(lam < 0)
        if self.last is not None and key != self.last[3]:
            self._crossing(self.last, (lam, value, dparam_ds, key))
        self.last = (lam, value, dparam_ds, key)
        self.negative = neg
        return lam

    def _crossing(self, before, after):
        """Classify zero crossings between two points: limit point if dparam/ds changed sign too.

        A change of the number of negative eigenvalues by ``k`` between points where the
        parameter's tangent component keeps its sign is ``k`` bifurcations; where it
        changes sign (a fold in between), one crossing is the limit point and any others
        are bifurcations near it.
        """
        (l0, v0, t0, n0), (l1, v1, t1, n1) = before, after
        k = abs(n1 - n0)
        if t0 is None or t1 is None:
            kind = "not classified (no load-path tangent: parameter stepping or a transient run)"
        elif t0 * t1 <= 0 or min(abs(t0), abs(t1)) <= 1e-6:
            # a located fold has dparam/ds ~ 1e-10 of either sign: it counts as a sign change
            kind = "limit point" if k == 1 else f"limit point and {k - 1} bifurcation(s)"
        else:
            kind = "bifurcation" if k == 1 else f"{k} bifurcations"
        what = "loss" if n1 > n0 else "regain"
        rec = {"event": what, "kind": kind, "from": v0, "to": v1, "lambda_min": [l0, l1], "negative": [n0, n1],
               "region": self.region()}
        self.losses.append(rec)
        log.warning("stability %s between %s and %s (lambda_min %.3g -> %.3g, %d -> %d negative): %s; %s", what,
                    v0, v1, l0, l1, n0, n1, kind, describe_region(rec["region"]))

    def region(self) -> dict:
        """Where the critical mode of the last computed point lives (:func:`mode_region`): a mode
        at one wall node is a mesh-scale fold, one over the whole part a pattern."""
        return mode_region(self.mech.basis, self.mode, boundaries=self.mech.mesh.boundaries)
