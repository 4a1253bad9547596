"""The typed scene: one frozen dataclass per table of the scene defaults, and :class:`RunSetup`.

The table classes are generated from :data:`splitgel.scene.defaults.DEFAULTS`, so that
every key of a table is a field of its class (``setup.time.dt0`` is ``time.dt0``) and a
key added to the defaults is a field without anything written here.  List values become
tuples and tables read-only mappings: nothing a run holds can be changed under it.

:func:`splitgel.run.setup.build_setup` builds a :class:`RunSetup` from a resolved scene;
this module holds the types only (no physics).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields, make_dataclass
from types import MappingProxyType

from ..coupling.driver import StepControl
from ..material.params import Gel
from ..scene.defaults import DEFAULTS, missing_value


def frozen(value):
    """``value`` with every list a tuple and every table a read-only mapping (recursively)."""
    if isinstance(value, Mapping):
        return MappingProxyType({k: frozen(v) for k, v in value.items()})
    if isinstance(value, (list, tuple)):
        return tuple(frozen(v) for v in value)
    return value


def plain(value):
    """The inverse of :func:`frozen`: tuples as lists, mappings as dicts (the resolved dict's shapes)."""
    if isinstance(value, Mapping):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


_TYPES = {bool: bool, int: int, float: float, str: str, list: tuple, dict: Mapping}


def _table_class(section: str):
    """The frozen dataclass of the ``[section]`` table: a field per key of the defaults, in order."""
    keys = DEFAULTS[section]
    title = section.capitalize()
    doc = [f"The ``[{section}]`` table of a resolved scene (one field per key of the defaults).", "",
           "Attributes", "----------"]
    for key, (default, meaning) in keys.items():
        doc += [f"{key} : {_TYPES.get(type(default), object).__name__}", f"    {meaning}"]

    def from_table(cls, table: Mapping | None):
        """The typed table of ``table`` (a key it lacks, as in an older checkpoint, takes the value it
        had before it existed: its default, or :data:`splitgel.scene.defaults.LEGACY`)."""
        table = table or {}
        return cls(**{k: frozen(table[k] if k in table else missing_value(section, k)) for k in DEFAULTS[section]})

    def items(self):
        """``(key, value)`` of every field, in the order of the defaults."""
        return [(f.name, getattr(self, f.name)) for f in fields(self)]

    def __reduce__(self):
        # read-only mappings do not pickle: rebuilt from the plain table
        return (type(self).from_table, ({k: plain(v) for k, v in self.items()},))

    cls = make_dataclass(f"{title}Table", [(k, _TYPES.get(type(d), object)) for k, (d, _) in keys.items()],
                         frozen=True, namespace={"from_table": classmethod(from_table), "items": items,
                                                 "__reduce__": __reduce__, "__doc__": "\n".join(doc)})
    cls.__module__ = __name__
    return cls


#: section name -> its table class, for every table of the defaults with schema keys
TABLES = {sec: _table_class(sec) for sec, keys in DEFAULTS.items() if keys}

SceneTable = TABLES["scene"]
MaterialTable = TABLES["material"]
InitialTable = TABLES["initial"]
BathTable = TABLES["bath"]
MeshTable = TABLES["mesh"]
LoadTable = TABLES["load"]
TimeTable = TABLES["time"]
SolverTable = TABLES["solver"]
StabilityTable = TABLES["stability"]
ImperfectionTable = TABLES["imperfection"]
ContactTable = TABLES["contact"]
OutputTable = TABLES["output"]


@dataclass(frozen=True, eq=False)
class RunSetup:
    """A resolved scene built once into what a run uses: its tables, typed, and what follows from them.

    Each table of the scene is a field of the same name (``setup.mesh.cells`` is
    ``mesh.cells``; ``bc`` is the read-only table of boundary name -> condition).  The
    derived quantities are computed once, by :func:`splitgel.run.setup.build_setup`.

    Attributes
    ----------
    resolved : dict
        The resolved scene it was built from: the record a run saves (summary.json,
        the checkpoint), and what ``--set`` overrides act on.
    gel : Gel
        The material of ``[material]``.
    F0 : tuple of float
        ``(l1, l2, l3)`` of the mesh state ``F0 = diag(l1, l2, l3)`` (``initial.stretch``).
    J0 : float
        ``l1 l2 l3``.
    free_axis : int
        The mesh axis whose faces are stress-free in the initial state.
    mechanics_bcs : Mapping
        The ``bc`` table as the mechanics takes it (roller -> symmetry, stretch tuples).
    symmetry_faces : tuple of str
        Boundaries whose condition holds the normal displacement (symmetry, roller).
    probes : Mapping
        Probe name -> point (mesh coordinates, a float array).
    step_control : StepControl
        The time stepping of ``[time]`` (every key), refreshed at ``output.checkpoint_every``.
    time_scale_s : float
        tbar's clock ``L^2 / D`` (s).
    T_init, mu_init : float or None
        Transient scenes: the gel's temperature right after t = 0 (the bath's if heat is not
        solved) and its chemical potential (``bath.mu`` if diffusion is not solved: method 2).
    mu_scale, T_scale : float or None
        Transient scenes: the initial jumps of mu and T that relative step tolerances refer to.
    """

    resolved: Mapping = field(repr=False)
    scene: SceneTable
    material: MaterialTable
    initial: InitialTable
    bath: BathTable
    mesh: MeshTable
    bc: Mapping
    load: LoadTable
    time: TimeTable
    solver: SolverTable
    stability: StabilityTable
    imperfection: ImperfectionTable
    contact: ContactTable
    output: OutputTable
    gel: Gel
    F0: tuple
    J0: float
    free_axis: int
    mechanics_bcs: Mapping
    symmetry_faces: tuple
    probes: Mapping = field(repr=False)
    step_control: StepControl = field(repr=False)
    time_scale_s: float = 0.0
    T_init: float | None = None
    mu_init: float | None = None
    mu_scale: float | None = None
    T_scale: float | None = None

    # -- what the physics list says ----------------------------------------------------
    @property
    def physics(self) -> tuple:
        return self.scene.physics

    @property
    def has_mechanics(self) -> bool:
        return "mechanics" in self.scene.physics

    @property
    def has_diffusion(self) -> bool:
        return "diffusion" in self.scene.physics

    @property
    def has_heat(self) -> bool:
        return "heat" in self.scene.physics

    @property
    def static(self) -> bool:
        """A static continuation (``scene.physics = ["mechanics"]``), not a transient run."""
        return tuple(self.scene.physics) == ("mechanics",)

    @property
    def dim(self) -> int:
        return 3 if self.scene.kind == "3d" else 2

    @property
    def bath_faces(self) -> tuple:
        return self.bath.faces

    # -- a static scene's load path ----------------------------------------------------
    @property
    def load_param(self) -> str:
        """``"T"`` or ``"mu"``: the parameter of the load path."""
        return "T" if self.load.T else "mu"

    @property
    def load_path(self) -> tuple:
        """``load.T`` or ``load.mu``, whichever is given."""
        return self.load.T if self.load.T else self.load.mu

    @property
    def arclength(self) -> bool:
        return self.load.continuation == "arclength"

    @property
    def contact_spec(self) -> dict | None:
        """The mechanics' ``contact`` argument (None without ``contact.faces``)."""
        ct = self.contact
        if not ct.faces:
            return None
        return {"faces": list(ct.faces), "penalty": ct.penalty, "depth": ct.depth or None, "relax": ct.relax}

    def table(self, section: str):
        """The typed table of ``section`` (``"bc"``: the read-only mapping)."""
        if section not in DEFAULTS:
            raise KeyError(section)
        return getattr(self, section)
