"""docs/model.md is the reference the docstrings cite: the citations must resolve, and
the checked values it prints must be what the code computes.
"""

import re
from pathlib import Path

import numpy as np
import pytest

from splitgel.equilibrium import free_swelling, uniaxial
from splitgel.material import Gel, law

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "docs" / "model.md"


def _sections() -> set[str]:
    """Section numbers of the headings ``## 7b. Title`` of docs/model.md."""
    return set(re.findall(r"^## (\d+b?)\. ", MODEL.read_text(), flags=re.M))


def _citations():
    """(file, section) for every "docs/model.md section(s) ..." in the package and docs."""
    pattern = re.compile(r"docs/model\.md\s+sections?\s+((?:\d+b?(?:\s*(?:,|and|-)\s*)?)+)")
    for path in sorted((ROOT / "splitgel").rglob("*.py")) + sorted((ROOT / "docs").rglob("*")):
        if not path.is_file() or path.suffix not in {".py", ".md"}:
            continue
        for match in pattern.finditer(path.read_text()):
            for number in re.findall(r"\d+b?", match.group(1)):
                yield path.relative_to(ROOT).as_posix(), number


def test_every_cited_section_exists():
    sections = _sections()
    cited = list(_citations())
    # the package cites the model in many places; finding none means the pattern broke
    assert len(cited) > 15
    missing = [(f, n) for f, n in cited if n not in sections]
    assert not missing, f"docs/model.md has no such section: {missing}"


def test_package_no_longer_cites_the_missing_model_file():
    stale = [p.relative_to(ROOT).as_posix() for p in (ROOT / "splitgel").rglob("*.py")
             if "MODEL.md" in p.read_text()]
    assert not stale


def _table_value(label: str) -> list[float]:
    """The numbers of the checked-values row of docs/model.md section 5 starting with ``label``."""
    for line in MODEL.read_text().splitlines():
        if line.startswith(f"| {label}"):
            cell = line.split("|")[2]
            return [float(x) for x in re.findall(r"-?\d+\.\d+", cell)]
    raise AssertionError(f"no row {label!r} in docs/model.md")


GEL = Gel(Nv=0.01)


@pytest.mark.parametrize("T", [303, 283])
def test_printed_free_swelling_stretch(T):
    (printed,) = _table_value(f"free-swelling stretch at {T} K")
    (state,) = free_swelling(GEL).states_at(float(T))
    assert state.stretch == pytest.approx(printed, abs=1e-6)


def test_printed_chemical_potential_jump():
    (printed,) = _table_value("`mu` of the 303 K state")
    (state,) = free_swelling(GEL).states_at(303.0)
    F = np.diag([state.stretch] * 3).reshape(3, 3, 1)
    # the unchanged 303 K gel at 283 K: mu with zero stress, from the local relation (Eq. 42)
    mu = law.local_mu(state.J, law.isochoric_invariant(F)[0], 0.0, 283.0, GEL)
    assert float(mu) == pytest.approx(printed, abs=1e-7)


@pytest.mark.parametrize("lam0,T,label", [(1.0, 283.0, "uniaxial `lam0 = 1`"),
                                          (2.0, 310.0, "uniaxial `lam0 = 2`")])
def test_printed_uniaxial_values(lam0, T, label):
    lateral, s33 = _table_value(label)
    states = uniaxial(GEL, lam0=lam0).states_at(T)
    stable = [s for s in states if s.stable]
    assert stable[0].extra["lateral_stretch"] == pytest.approx(lateral, abs=1e-6)
    # Eq. 60 from the printed lateral stretch reproduces the printed stress
    assert GEL.Nv / (lam0 * lateral**2) * (lam0**2 - lateral**2) == pytest.approx(s33, abs=1e-6)
