"""Heat vs diffusion on the cube (paper Figs. 7-10 and its 'three orders' claim).

Method 1 (heat instantaneous): dJ'/dtbar = Div0(M Grad0 mu) with mu(t=0+) = -0.0160537
in the gel and 0 at the bath faces.  Method 2 (diffusion instantaneous): mu = 0 and
J' rho c dT/dtbar = Div0(J' (k/D) C'^-1 Grad0 T).  Both: the two at once with dJ/dT.
Checks: every run ends at the analytic free-swelling stretch at 283 K (3.067311,
Nv = 0.01); the ratio of the total swelling times (D within 1 % of its change).

    python studies/timescale.py [OUT] [CELLS] [ORDER]
"""

import sys

from splitgel.timescale import compare


def main(out="runs/timescale", cells=3, order=1):
    # the study's own folder: an earlier comparison there is replaced, anything else refused
    return compare(out, cells=(cells,) * 3, order=order, overwrite=True)


if __name__ == "__main__":
    a = sys.argv[1:]
    result = main(a[0] if a else "runs/timescale", int(a[1]) if len(a) > 1 else 3, int(a[2]) if len(a) > 2 else 1)
    print(result["sentence"])
