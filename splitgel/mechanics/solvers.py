"""Linear solvers, chosen by name or passed as a callable ``(A, b) -> x``.

``"superlu"`` is scipy's SuperLU in symmetric mode: minimum-degree ordering on
``A^T + A`` and diagonal pivots (the tangent is symmetric).  On 14.7k-dof 3-D
meshes this factorises in about 1.5-2 s against 3-8 s for scipy's default
(COLAMD with partial pivoting), because it fills in half as much.  Without
pivoting an indefinite tangent (near a limit point) could factorise badly, so
the solution is checked and, if its residual is poor, recomputed with the
pivoting default.  ``"superlu-colamd"`` is scipy's default, for comparison.

``"pardiso"`` is MKL PARDISO through ``pypardiso`` (optional: ``pip install
splitgel[pardiso]``; MKL is about 1 GB installed, so splitgel does not depend
on it).  It factorises in real unsymmetric mode with METIS ordering on both
cores (:class:`PardisoLU`, called through pypardiso's MKL entry point with
arrays as they are), keeps the symbolic analysis while the sparsity pattern
stays, and runs in conditional-reproducibility mode so that a resumed run
repeats the original to the bit.  On the 8^3 Q2 cube's coupled matrix (15.3k
unknowns) it factorises in 0.5 s and solves in 12-15 ms, against 2.45 s and
18 ms for ``"superlu"``.  The coupled step's kept factorisation uses it too
where the mechanics' solver is ``"pardiso"``.  A poor residual or a failure
falls back to ``"superlu"``.  The last factor stays in MKL's memory until the
next solve or :func:`release_pardiso`.

``"gmres-amg"`` is GMRES (scipy, restarted) preconditioned by one V-cycle of
smoothed-aggregation AMG (``pyamg``) built on 3x3 nodal blocks, with the rigid-body
modes of the *current* configuration ``X + u`` at every dof location (Q2 mid-side
and centre nodes included) as near-null space.  Its set-up costs about one or two
fresh Krylov solves, so the hierarchy is kept and reused as the preconditioner of later tangents
(the next Newton iterations, the next solves of a transient run) while it still
converges in at most about twice the iterations it took when fresh; then it is
rebuilt from the current tangent and configuration.  Its cost grows more slowly
with the number of unknowns than a sparse direct factorisation's in 3-D: on Q1
cubes (``validation/bench_scaling.py``) the Newton-solve time grows with log-log
slope 1.6 against 2.1 for SuperLU (Krylov iterations per solve 27 at 2.2k
unknowns, 45 at 47k-108k: the preconditioner is not quite mesh-independent), and
it is faster from about 40k unknowns on (2x at 47k, with 0.63x the memory).  On
Q2 meshes it is still 2.5x slower than SuperLU at 28k unknowns.  The Krylov solve is
stopped early when its rate cannot reach the tolerance within the iteration cap;
a tangent that is indefinite (the first Newton iterations after a large
temperature jump) usually stalls it, and the solve then falls back to
``"superlu"``.  ``"cg-amg"`` is the same preconditioner with conjugate gradients
and no reuse (it breaks down on indefinite tangents; kept for comparison).

``"auto"`` chooses by the size of the system (:func:`choose`): ``"gmres-amg"``
for 3-D systems from ``AUTO_AMG_MIN`` unknowns on (40k for order 1, 100k for
order 2), below that
``"pardiso"`` where pypardiso is installed and the system has at least
``AUTO_PARDISO_MIN`` unknowns, else ``"superlu"``.  The choice and its reason are
returned so that a run can record them.

Every solver returned by :func:`get_solver` for a name keeps ``stats``: linear
solves, factorisations (direct solves and direct fallbacks), Krylov iterations,
AMG set-ups and direct fallbacks.
"""

from __future__ import annotations

import hashlib
import logging
import warnings

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import InputError

log = logging.getLogger(__name__)

#: "auto" uses pardiso from this many unknowns on (at 2187 dofs SuperLU was as fast)
AUTO_PARDISO_MIN = 4000

#: "auto" uses gmres-amg for 3-D systems from this many unknowns on, by element order.
#: validation/bench_scaling.py (Newton solve 303 -> 300 K, 2 shared cores): Q1 cubes,
#: SuperLU/AMG time 0.93 at 27.8k dofs, 2.0 at 46.9k; Q2 (denser rows, more Krylov
#: iterations) AMG still 2.5x slower at 27.8k: 100k is extrapolated from the slopes
AUTO_AMG_MIN = {1: 40000, 2: 100000}

#: with pypardiso installed (PARDISO is 2.4-3.5x faster than SuperLU at 14.7k dofs;
#: not measured against AMG here): the thresholds above times this
AUTO_AMG_PARDISO_FACTOR = 3

STAT_KEYS = ("linear_solves", "factorizations", "krylov_iterations", "amg_setups", "direct_fallbacks")


def new_stats():
    """Zeroed solver counters (see :data:`STAT_KEYS`)."""
    return dict.fromkeys(STAT_KEYS, 0)

#: relative residual below which a solution is accepted without the fallback
ACCEPT = 1e-8


def _good(A, x, b, tol=ACCEPT):
    return bool(np.all(np.isfinite(x)) and np.linalg.norm(A @ x - b) <= tol * np.linalg.norm(b))


class SymmetricLU:
    """SuperLU in symmetric mode (diagonal pivots, minimum degree on A^T + A), kept for reuse.

    About twice as fast as COLAMD with partial pivoting on the gel's tangents, with half
    the fill.  The first solve checks the residual; a poor one (an indefinite tangent
    factorised without pivots) switches this factorisation to COLAMD with partial
    pivoting, as does an exactly singular pivot.

    Parameters
    ----------
    K : sparse matrix
    stats : dict, optional
        Solver counters; ``factorizations`` is counted here (the fallback too).
    pivoting : bool or None
        Rebuild a factorisation whose variant is known (a kept one restored from a
        checkpoint): True factorises with COLAMD and partial pivoting, False in symmetric
        mode without the first solve's check; None (default) decides as above.

    Attributes
    ----------
    pivoting : bool
        Whether this factorisation is the pivoting one.
    """

    #: which solver factorised (as :class:`PardisoLU`'s)
    backend = "superlu"

    def __init__(self, K, stats=None, pivoting=None):
        self.A = sp.csc_matrix(K)
        self.stats = stats
        self.checked = pivoting is not None
        self.pivoting = False
        if pivoting:
            self._pivoting()
            return
        self._count()
        try:
            self.lu = spla.splu(self.A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                options={"SymmetricMode": True})
        except RuntimeError:  # exactly singular pivot
            self._pivoting()

    def _count(self):
        if self.stats is not None:
            self.stats["factorizations"] += 1

    def _pivoting(self):
        self._count()
        self.lu = spla.splu(self.A, permc_spec="COLAMD")
        self.checked = self.pivoting = True

    def solve(self, b):
        x = self.lu.solve(b)
        if not self.checked:
            self.checked = True
            if not _good(self.A, x, b):
                self._pivoting()
                x = self.lu.solve(b)
        return x


def _superlu_symmetric(A, b, stats=None):
    return SymmetricLU(A, stats).solve(b)


def _superlu_colamd(A, b, stats=None):
    if stats is not None:
        stats["factorizations"] += 1
    return spla.spsolve(sp.csc_matrix(A), b, permc_spec="COLAMD")


class _Direct:
    """A direct solver ``(A, b) -> x`` that counts its solves and factorisations."""

    def __init__(self, fn, name):
        self.fn, self.name, self.stats = fn, name, new_stats()
        self.__name__ = name

    def __call__(self, A, b):
        self.stats["linear_solves"] += 1
        return self.fn(A, b, self.stats)


def _have(module):
    try:
        __import__(module)
        return True
    except ImportError:
        return False


_PARDISO = None  # one PyPardisoSolver per process: creating one costs ~0.4 s (library search)
_DRAINED = None  # the handle of the "pardiso" solver's solves (one per process)


def _pattern_key(A):
    return (A.shape, hashlib.sha1(A.indptr).hexdigest(), hashlib.sha1(A.indices).hexdigest())


def _pardiso_factory():
    library = _pardiso_library()
    if library is None:
        raise ImportError("pypardiso is not installed, or has no MKL entry point")

    def pardiso(A, b, stats=None):
        # Newton tangents share one pattern: the handle keeps the symbolic analysis (METIS,
        # 25-40 % of a solve at 14.7k dofs) and redoes the numerical factorisation each call.
        # The factor stays in MKL's memory until the next call or release_pardiso().
        global _DRAINED
        if _DRAINED is None:
            _DRAINED = _PardisoHandle(library)
        if stats is not None:
            stats["factorizations"] += 1
        lu = PardisoLU(A, _DRAINED)
        x = lu.solve(np.asarray(b, dtype=float))
        if lu.backend != "pardiso" and stats is not None:
            stats["direct_fallbacks"] += 1
            stats["factorizations"] += 1
        return x
    return pardiso


def release_pardiso():
    """Free the ``"pardiso"`` solver's factor and analysis (if any)."""
    if _DRAINED is not None:
        _DRAINED.release()


#: PARDISO's conditional numerical reproducibility (iparm 34, in threads): with it a factorisation
#: and its solves are the same to the bit whatever the number of threads, so that a resumed run
#: repeats the original.  Measured on the 8^3 cube's coupled matrix (15.3k unknowns, 2 cores):
#: without it two factorisations of one matrix differ by 1.5e-11; with 2 here, runs on 1 and on
#: 2 threads agree to the bit, at little cost (a refactorisation with the analysis kept 0.32
#: against 0.31 s, a solve 10.9 against 9.3 ms; SuperLU 2.45 s and 18 ms)
PARDISO_CNR_THREADS = 2

#: iparm of the kept factorisations (1-based keys, MKL's documentation): user values, METIS
#: ordering, pivot perturbation 1e-13, no iterative refinement, CNR, zero-based indices (the
#: arrays are passed as they are; pypardiso's own call copies them to one-based every time).
#: Scaling and matching (iparm 11, 13) are left off: on the coupled matrix they perturbed 2-3
#: pivots and left residuals of 1e-2, where the plain factorisation solves to 5e-15
PARDISO_IPARM = {1: 1, 2: 2, 10: 13, 34: PARDISO_CNR_THREADS, 35: 1}


def _pardiso_library():
    """MKL's ``pardiso`` entry point and its handle type (found by pypardiso), or None."""
    global _PARDISO
    try:
        import pypardiso  # optional; see module docstring
    except ImportError:
        return None
    if _PARDISO is None:
        _PARDISO = pypardiso.PyPardisoSolver(mtype=11)
    fn, pt = getattr(_PARDISO, "_mkl_pardiso", None), getattr(_PARDISO, "_pt_type", None)
    return None if fn is None or pt is None else (fn, pt)


class _PardisoHandle:
    """One MKL PARDISO instance (``pt``): the analysis of the last pattern and the last factor."""

    def __init__(self, library):
        self.fn, (self.ctype, dtype) = library
        self.pt = np.zeros(64, dtype=dtype)
        self.iparm = np.zeros(64, dtype=np.int32)
        for k, v in PARDISO_IPARM.items():
            self.iparm[k - 1] = v
        self.pattern = None
        self.generation = 0
        self.n = 0
        #: a factor is held (phase 22 done, not freed since)
        self.factored = False
        #: symbolic analyses made (one per new sparsity pattern)
        self.analyses = 0
        self._perm = np.zeros(0, dtype=np.int32)

    def call(self, phase, A, b=None):
        import ctypes

        i32, f64 = ctypes.POINTER(ctypes.c_int32), ctypes.POINTER(ctypes.c_double)
        n = A.shape[0]
        b = np.zeros(n) if b is None else np.ascontiguousarray(b, dtype=float)
        x = np.zeros_like(b)
        err = ctypes.c_int32(0)
        if self._perm.size != n:  # unused (no user ordering), but PARDISO reads an array of n
            self._perm = np.zeros(n, dtype=np.int32)
        perm = self._perm
        self.fn(self.pt.ctypes.data_as(ctypes.POINTER(self.ctype)), ctypes.byref(ctypes.c_int32(1)),
                ctypes.byref(ctypes.c_int32(1)), ctypes.byref(ctypes.c_int32(11)), ctypes.byref(ctypes.c_int32(phase)),
                ctypes.byref(ctypes.c_int32(n)), A.data.ctypes.data_as(f64), A.indptr.ctypes.data_as(i32),
                A.indices.ctypes.data_as(i32), perm.ctypes.data_as(i32), ctypes.byref(ctypes.c_int32(1)),
                self.iparm.ctypes.data_as(i32), ctypes.byref(ctypes.c_int32(0)), b.ctypes.data_as(f64),
                x.ctypes.data_as(f64), ctypes.byref(err))
        if err.value != 0:
            raise RuntimeError(f"PARDISO phase {phase} failed with error {err.value}")
        return x

    def release(self):
        """Free the analysis and the factor (phase -1)."""
        if self.n:
            try:
                self.call(-1, _EMPTY)
            except Exception:  # pragma: no cover - nothing held, or the interpreter is shutting down
                pass
        self.pattern, self.n, self.factored = None, 0, False
        self.generation += 1  # a factor made before is gone: its PardisoLU must not solve

    def free_factor(self):
        """Free the factor's memory (phase 0), keeping the analysis: the next factorisation of
        the same pattern is then bit for bit the one it would have been (checked on the 12^3 Q2
        cube's coupled matrix: 1.18 GB resident with the factor, 0.53 GB after)."""
        if self.n and self.factored:
            try:
                self.call(0, _EMPTY)
                self.factored = False
            except RuntimeError as exc:  # never seen; the whole instance goes then
                log.info("pardiso: freeing the factor failed (%s); releasing the instance", exc)
                self.release()
        self.generation += 1  # the freed factor's PardisoLU must not solve

    def __del__(self):
        self.release()


class _Empty:
    """A 1x1 CSR-like matrix made of plain arrays: phase -1 needs one, and ``__del__`` may run
    while the interpreter shuts down, when scipy can no longer build matrices."""

    shape = (1, 1)
    data = np.zeros(1)
    indptr = np.array([0, 1], dtype=np.int32)
    indices = np.zeros(1, dtype=np.int32)


_EMPTY = _Empty()


class PardisoLU:
    """A kept MKL PARDISO factorisation with :class:`SymmetricLU`'s interface.

    Real unsymmetric mode with METIS ordering on both cores, in conditional-reproducibility
    mode (:data:`PARDISO_CNR_THREADS`): the same bits as on a resumed run.  The handle keeps
    the symbolic analysis while the sparsity pattern stays (a factorisation then costs about
    60 % of a fresh one).  A handle holds one factor, so a new factorisation in it retires
    the previous object (its :meth:`solve` raises).  The first solve checks the residual; a
    poor one, or a failed factorisation, switches to :class:`SymmetricLU` (which may pivot).

    Parameters
    ----------
    K : sparse matrix
    handle : _PardisoHandle
    checked : bool
        Skip the first solve's check (a factorisation rebuilt from a checkpoint).

    Attributes
    ----------
    backend : str
        ``"pardiso"``, or ``"superlu"`` after the switch.
    pivoting : bool
        As :class:`SymmetricLU`'s (False for PARDISO itself).
    """

    def __init__(self, K, handle, checked=False):
        A = sp.csr_matrix(K, dtype=float)
        if A is K:  # sorted and given 32-bit indices below: not the caller's matrix
            A = A.copy()
        A.sort_indices()
        A.indptr, A.indices = A.indptr.astype(np.int32), A.indices.astype(np.int32)
        self.A, self.handle, self.checked = A, handle, bool(checked)
        self.backend, self.pivoting, self._superlu = "pardiso", False, None
        try:
            key = _pattern_key(A)
            if handle.pattern != key:
                handle.release()
                handle.call(11, A)
                handle.pattern, handle.n = key, A.shape[0]
                handle.analyses += 1
            handle.call(22, A)
            handle.factored = True
            handle.generation += 1
            self.generation = handle.generation
        except RuntimeError as exc:
            log.info("pardiso factorisation failed (%s): SuperLU instead", exc)
            handle.release()
            self._switch()

    def _switch(self):
        self._superlu = SymmetricLU(self.A)
        self.backend, self.checked = "superlu", True

    def solve(self, b):
        if self._superlu is not None:
            x = self._superlu.solve(b)
            self.pivoting = self._superlu.pivoting
            return x
        if self.handle.generation != self.generation:
            raise RuntimeError("a later factorisation in this PARDISO handle replaced this one")
        try:
            x = self.handle.call(33, self.A, b)
        except RuntimeError as exc:
            log.info("pardiso solve failed (%s): SuperLU instead", exc)
            self._switch()
            return self.solve(b)
        if not self.checked:
            self.checked = True
            if not _good(self.A, x, b):
                log.info("pardiso: poor residual, SuperLU instead")
                self._switch()
                return self.solve(b)
        return x


def kept_factorizer(backend="superlu"):
    """``factorize(K, pivoting=None, backend=None)`` for a :class:`~splitgel.mechanics.newton.FactorCache`.

    ``backend="pardiso"`` (where pypardiso is installed) factorises with :class:`PardisoLU` in
    one handle of its own, else with :class:`SymmetricLU`; ``pivoting`` and ``backend`` rebuild
    a factorisation of known kind (a checkpoint's), as ``SymmetricLU(pivoting=)`` does.
    """
    library = _pardiso_library() if backend == "pardiso" else None
    handle = _PardisoHandle(library) if library is not None else None

    def factorize(K, pivoting=None, backend=None):
        if handle is not None and backend in (None, "pardiso"):
            return PardisoLU(K, handle, checked=backend == "pardiso")
        return SymmetricLU(K, pivoting=pivoting)
    factorize.backend = "pardiso" if handle is not None else "superlu"
    # a dropped PARDISO factorisation stays in MKL's memory until the handle is used again;
    # FactorCache.clear frees it (a SuperLU one goes with its object)
    factorize.free = handle.free_factor if handle is not None else None
    return factorize


def _modes(near_nullspace):
    return near_nullspace() if callable(near_nullspace) else near_nullspace


def _hierarchy(A, near_nullspace, blocksize):
    import pyamg  # optional; see module docstring

    A = sp.csr_matrix(A)
    if blocksize > 1 and A.shape[0] % blocksize == 0:
        # nodal aggregation: the components of a node stay together (elasticity)
        A = A.tobsr(blocksize=(blocksize, blocksize))
    return pyamg.smoothed_aggregation_solver(A, B=_modes(near_nullspace), symmetry="symmetric")


class _Stalled(Exception):
    """Raised from the Krylov callback to stop a solve that will not converge in time."""


class AMGKrylov:
    """GMRES preconditioned by smoothed-aggregation AMG, hierarchy kept across solves.

    Parameters
    ----------
    near_nullspace : ndarray (ndofs, nmodes) or callable() -> ndarray, optional
        Near-null space of the operator (rigid-body modes); a callable is
        evaluated at each set-up, so that the modes follow the configuration.
    blocksize : int
        Unknowns per node (aggregation on nodal blocks).
    tol : float
        Relative residual ``||A x - b|| / ||b||`` asked of GMRES.
    restart : int
    max_iterations : int
        Krylov iterations at most for one solve with a fresh hierarchy.
    reuse : bool
        Keep the hierarchy for later matrices (same shape) while it works:
        with a kept hierarchy a solve may take at most ``reuse_factor`` times
        (and 10 more than) the iterations of its fresh solve, else the
        hierarchy is rebuilt from the current matrix.
    accel : {"gmres", "cg"}

    Attributes
    ----------
    stats : dict
        Counters, see :data:`STAT_KEYS`.
    last : dict
        The last solve: ``iterations``, ``reused``, ``setup`` (a hierarchy was
        built), ``fallback`` (the direct solver answered).
    """

    def __init__(self, near_nullspace=None, blocksize=1, tol=1e-10, restart=50, max_iterations=150,
                 reuse=True, reuse_factor=2.0, accel="gmres"):
        import pyamg  # noqa: F401 - fail at construction if missing

        self.near_nullspace, self.blocksize = near_nullspace, int(blocksize)
        self.tol, self.restart, self.max_iterations = float(tol), int(restart), int(max_iterations)
        self.reuse, self.reuse_factor, self.accel = bool(reuse), float(reuse_factor), accel
        self.__name__ = "gmres-amg" if accel == "gmres" else "cg-amg"
        self.stats = new_stats()
        self.last = {}
        self._ml = None
        self._fresh_iterations = None
        # back-off after a fallback: the next tangents (same Newton solve, same
        # temperature jump) are likely indefinite too, so the next 1, 2, 4, ... solves
        # go straight to the direct solver instead of paying set-up and a stalled GMRES
        self._skip, self._backoff = 0, 1

    def forget(self):
        """Drop the kept hierarchy and the fallback back-off (the next solve builds one)."""
        self._ml = None
        self._skip, self._backoff = 0, 1

    def _krylov(self, A, b, ml, limit):
        """``(x, iterations)``; ``x`` is None if it did not reach the tolerance within ``limit``."""
        count = [0, None]

        def monitor(r):
            # r: GMRES's (preconditioned) residual estimate; CG passes the iterate
            count[0] += 1
            if count[0] >= limit:
                raise _Stalled
            if self.accel != "gmres":
                return
            if count[1] is None:
                count[1] = r
            elif count[0] >= 20 and r > 0:
                # stop early when the average rate so far needs far more than the cap
                rate = (r / count[1]) ** (1.0 / (count[0] - 1))
                if rate >= 1.0 or np.log(self.tol) / np.log(rate) > 2 * limit:
                    raise _Stalled
        M = ml.aspreconditioner(cycle="V")
        x = None
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # pyamg/scipy notes on indefinite matrices
                if self.accel == "gmres":
                    x, info = spla.gmres(A, b, rtol=self.tol, atol=0.0, restart=self.restart,
                                         maxiter=limit // self.restart + 2, M=M, callback=monitor,
                                         callback_type="pr_norm")
                else:
                    x, info = spla.cg(A, b, rtol=self.tol, atol=0.0, maxiter=limit, M=M, callback=monitor)
            if info != 0 or not _good(A, x, b, max(ACCEPT, 10 * self.tol)):
                x = None
        except _Stalled:
            x = None
        self.stats["krylov_iterations"] += count[0]
        return x, count[0]

    def __call__(self, A, b):
        self.stats["linear_solves"] += 1
        A = sp.csr_matrix(A)
        b = np.asarray(b, dtype=float)
        self.last = {"iterations": 0, "reused": False, "setup": False, "fallback": False}
        if self._skip > 0:
            self._skip -= 1
            return self._direct(A, b)
        if self.reuse and self._ml is not None and self._ml.levels[0].A.shape == A.shape:
            limit = int(min(self.max_iterations,
                            max(self.reuse_factor * self._fresh_iterations, self._fresh_iterations + 10)))
            x, its = self._krylov(A, b, self._ml, limit)
            self.last["iterations"] += its
            if x is not None:
                self.last["reused"] = True
                return x
            log.debug("%s: kept hierarchy needed more than %d iterations, rebuilding", self.__name__, limit)
        self._ml = None
        try:
            ml = _hierarchy(A, self.near_nullspace, self.blocksize)
            self.stats["amg_setups"] += 1
            self.last["setup"] = True
            x, its = self._krylov(A, b, ml, self.max_iterations)
            self.last["iterations"] += its
            if x is not None:
                if self.reuse:
                    self._ml, self._fresh_iterations = ml, max(its, 1)
                self._backoff = 1
                return x
            log.info("%s did not converge in %d iterations (indefinite tangent?), falling back to SuperLU",
                     self.__name__, its)
        except Exception as exc:  # noqa: BLE001 - any set-up trouble: the direct solver answers
            log.info("%s failed (%s), falling back to SuperLU", self.__name__, exc)
        self._skip, self._backoff = self._backoff, min(2 * self._backoff, 8)
        return self._direct(A, b)

    def _direct(self, A, b):
        self.stats["direct_fallbacks"] += 1
        self.last["fallback"] = True
        return _superlu_symmetric(A, b, self.stats)


def available():
    """Names of the solvers usable on this machine."""
    names = ["superlu", "superlu-colamd"]
    if _have("pypardiso"):
        names.append("pardiso")
    if _have("pyamg"):
        names += ["gmres-amg", "cg-amg"]
    return names


def choose(ndofs, dim=3, order=1):
    """The solver ``"auto"`` uses for a system of ``ndofs`` unknowns, and why.

    Parameters
    ----------
    ndofs : int
    dim : int
        Space dimension (2-D systems stay direct: nested-dissection fill is moderate).
    order : int
        Element degree (Q2/P2 rows are denser and need more Krylov iterations).

    Returns
    -------
    name : str
    reason : str
    """
    ndofs = int(ndofs)
    pardiso = _have("pypardiso")
    amg_min = AUTO_AMG_MIN[min(max(int(order), 1), 2)] * (AUTO_AMG_PARDISO_FACTOR if pardiso else 1)
    if dim == 3 and ndofs >= amg_min and _have("pyamg"):
        return "gmres-amg", (f"{ndofs} unknowns >= {amg_min} (3-D, order {order}): AMG-preconditioned GMRES "
                             f"grows more slowly than a direct factorisation in time and memory")
    if pardiso and ndofs >= AUTO_PARDISO_MIN:
        return "pardiso", f"{ndofs} unknowns >= {AUTO_PARDISO_MIN} and pypardiso installed"
    if dim != 3:
        return "superlu", f"{ndofs} unknowns in 2-D: direct factorisation fill stays moderate"
    why = f"{ndofs} unknowns < {amg_min} (3-D, order {order}): a direct factorisation is as fast or faster"
    if ndofs >= amg_min:
        why = f"{ndofs} unknowns but pyamg is not installed"
    return "superlu", why


class _Auto:
    """``"auto"`` for callers that do not know the size in advance: chooses per matrix."""

    def __init__(self, near_nullspace=None, blocksize=3, order=1):
        self.near_nullspace, self.blocksize, self.order = near_nullspace, blocksize, order
        self._solvers = {}
        self.choice = None
        self.__name__ = "auto"

    @property
    def stats(self):
        out = new_stats()
        for s in self._solvers.values():
            for k in STAT_KEYS:
                out[k] += s.stats[k]
        return out

    def forget(self):
        """Drop what the solvers keep (AMG hierarchies)."""
        for s in self._solvers.values():
            if hasattr(s, "forget"):
                s.forget()

    def __call__(self, A, b):
        name, reason = choose(A.shape[0], 3 if self.blocksize == 3 else 2, self.order)
        self.choice = {"solver": name, "reason": reason}
        if name not in self._solvers:
            self._solvers[name] = get_solver(name, self.near_nullspace, self.blocksize)
        return self._solvers[name](A, b)


def get_solver(solver, near_nullspace=None, blocksize=3):
    """A callable ``(A, b) -> x`` for a name or a callable.

    Parameters
    ----------
    solver : str or callable
        ``"superlu"``, ``"superlu-colamd"``, ``"pardiso"``, ``"gmres-amg"``,
        ``"cg-amg"``, ``"auto"`` (by size per matrix, see :func:`choose`) or a
        callable (returned as it is).
    near_nullspace : ndarray or callable, optional
        Rigid-body modes (ndofs, nmodes) for AMG, or a callable giving them
        at each hierarchy set-up.
    blocksize : int
        Unknowns per node (AMG aggregation).

    Returns
    -------
    callable
        For a name: an object with ``stats`` (:data:`STAT_KEYS`).
    """
    if callable(solver):
        return solver
    if solver == "auto":
        return _Auto(near_nullspace, blocksize)
    if solver == "superlu":
        return _Direct(_superlu_symmetric, "superlu")
    if solver == "superlu-colamd":
        return _Direct(_superlu_colamd, "superlu-colamd")
    if solver == "pardiso":
        try:
            return _Direct(_pardiso_factory(), "pardiso")
        except ImportError:
            raise InputError("solver 'pardiso' needs pypardiso (pip install splitgel[pardiso]), "
                             "which is not installed") from None
    if solver in ("gmres-amg", "cg-amg"):
        try:
            if solver == "cg-amg":
                return AMGKrylov(near_nullspace, blocksize, tol=1e-10, max_iterations=200, reuse=False, accel="cg")
            return AMGKrylov(near_nullspace, blocksize)
        except ImportError:
            raise InputError(f"solver {solver!r} needs pyamg, which is not installed") from None
    raise InputError(f"unknown linear solver {solver!r}; available: {', '.join(available() + ['auto'])} "
                     "or a callable")
