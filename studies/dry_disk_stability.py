"""Is a stalled dry-disk run physics or numerics?  The drained stability of its checkpoint.

The swelling of a dry gel puts a swollen skin on a dry core that holds it laterally: a
laterally constrained layer swollen to J ~ 30 has a vertical-to-lateral stretch ratio far
above the crease threshold of about 2.4 (Hong, Zhao & Suo 2009), so the skin is expected to
lose stability (crease) early.  A fixed-stress or Newton stall there may then be physics.

This script takes a run folder (``splitgel run studies/dry_disk_B07.toml --out DIR``, killed
or failed), rebuilds the scene's mechanics, reads the checkpointed state and computes the
lowest eigenvalues of the drained tangent ``K phi = lambda M phi`` at that state
(:mod:`splitgel.mechanics.stability`, the monitor of the static scenes), with the cells' mu
reconstructed at the quadrature points exactly as the run does.  It prints ``lambda_min``,
the number of negative eigenvalues and where the critical mode is largest.

    python studies/dry_disk_stability.py runs/dry_disk_B07
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def drained_stability(folder: Path, modes: int = 3) -> dict:
    """``lambda_min``, the negative count and the critical mode's location at the checkpoint of ``folder``.

    Parameters
    ----------
    folder : Path
        A transient run folder with a checkpoint.
    modes : int
        Eigenvalues computed.

    Returns
    -------
    dict
        ``tbar``, ``lambdas`` (ascending), ``negative`` (None if the inertia could not be read),
        ``mode_at`` (mesh coordinates of the largest displacement of the critical mode) and
        ``J_range`` (cell J, min and max).
    """
    from splitgel.mechanics.stability import lowest_eigenvalues, mass_matrix
    from splitgel.run import checkpoint
    from splitgel.run.transient import TransientRun

    arrays, manifest = checkpoint.read(Path(folder) / "checkpoint")
    tr = TransientRun(manifest["scene"]["resolved"])
    tr._bath_acts()  # the checkpointed state is after t = 0: the bath value acts on the bath faces
    u, mu, T = arrays["u"], arrays["mu"], arrays["T"]
    mech = tr.mech
    mu_q = mech._at_points(mu, tr.mu_bath) if hasattr(mech, "_at_points") else mu
    T_q = mech._at_points(T, tr.T_bath) if hasattr(mech, "_at_points") else T
    core = getattr(mech, "mech", mech)
    K = core.tangent(u, mu_q, T_q)
    w, vec, neg = lowest_eigenvalues(K, mass_matrix(core), core.free, modes)
    mode = vec[:, 0].reshape(-1, core.dim) if vec.shape[0] % core.dim == 0 else None
    at = None
    if mode is not None:
        nodal = core.nodal_displacement(vec[:, 0])
        k = int(np.argmax(np.linalg.norm(nodal, axis=1)))
        at = core.mesh.p[:, k].tolist() if k < core.mesh.p.shape[1] else None
    J = core.cell_fields(u, mu_q, T_q)["J"]
    return {"tbar": float(manifest["meta"].get("t", np.nan)), "lambdas": [float(x) for x in w],
            "negative": neg, "mode_at": at, "J_range": [float(np.min(J)), float(np.max(J))]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", help="a run folder with a checkpoint")
    p.add_argument("--modes", type=int, default=3)
    args = p.parse_args(argv)
    from splitgel.errors import InputError

    try:
        out = drained_stability(Path(args.run), args.modes)
    except InputError as exc:
        sys.stderr.write(f"dry_disk_stability: error: {exc}\n")
        return 2
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
