"""Every study under studies/ imports cleanly and says what it checks (issue 15 item 4).

The figure studies (``fig*.py``) read top to bottom: a docstring with the maths and the
numbers expected, and a ``main`` that runs, checks and draws.  Their numbers are asserted
by their own tests at a small size (test_studies_analytic.py, test_dry_disk.py, ...); this
test guards the convention for every study, present and future, so that none is left
without a home or an import.
"""

import importlib
from pathlib import Path

import pytest

STUDIES = sorted(p.stem for p in (Path(__file__).resolve().parents[1] / "studies").glob("*.py"))


def test_there_are_studies():
    assert {"fig3_free_swelling", "fig4_uniaxial", "fig5_s33", "fig6_dry_disks", "timescale"} <= set(STUDIES)


@pytest.mark.parametrize("name", STUDIES)
def test_study_imports_and_documents_itself(name):
    mod = importlib.import_module(name)
    doc = (mod.__doc__ or "").strip()
    assert len(doc) > 150, f"studies/{name}.py needs a docstring that says what it computes and checks"
    if name.startswith("fig") or name == "timescale":
        assert callable(getattr(mod, "main", None)), f"studies/{name}.py: a figure study has a main()"
