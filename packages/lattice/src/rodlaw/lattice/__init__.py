"""rodlaw.lattice: 3-D spring lattices solved for large-deformation static equilibrium.

>>> from rodlaw.lattice import Lattice, TipLoad, solve_static
>>> lat = Lattice.cantilever(cells=30, section=(2, 2))
>>> eq = solve_static(lat, TipLoad(force=(0, 0.004, 0)))
>>> eq.converged, eq.stable
(True, True)
"""

from importlib.metadata import PackageNotFoundError, version

from .assembly import Assembler, Tangent
from .continuation import ArcLength, LoadStepping
from .equilibrium import Equilibrium
from .errors import ConvergenceError, LargeStrainWarning, LatticeWarning
from .geometry import FAMILIES, Lattice
from .linsolve import (
    BandedSolver,
    CallableSolver,
    Factorization,
    LinearSolver,
    SingularTangentError,
    SuperLUSolver,
)
from .loads import LoadModel, NodalLoad, TipLoad, tip_wrench_forces
from .newton import NewtonOptions
from .relaxation import RelaxationOptions
from .rotations import best_fit_rotation, rotation_vector
from .section_law import SectionLawCurve, section_law_curve
from .sections import (
    SectionFrames,
    SectionResultants,
    centerline,
    section_curvature,
    section_frames,
    section_resultants,
)
from .solve import METHODS, solve_static
from .springs import (
    DEFAULT_STRAIN_RANGE,
    CubicSpring,
    FamilySprings,
    LinearSpring,
    SpringLaw,
    law_strain_range,
    spring_law_from_spec,
)
from .stiffness import stiffness_references

try:
    __version__ = version("rodlaw-lattice")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"

__all__ = [
    "DEFAULT_STRAIN_RANGE",
    "FAMILIES",
    "METHODS",
    "ArcLength",
    "Assembler",
    "BandedSolver",
    "CallableSolver",
    "ConvergenceError",
    "CubicSpring",
    "Equilibrium",
    "Factorization",
    "FamilySprings",
    "LargeStrainWarning",
    "Lattice",
    "LatticeWarning",
    "LinearSolver",
    "LinearSpring",
    "LoadModel",
    "LoadStepping",
    "NewtonOptions",
    "NodalLoad",
    "RelaxationOptions",
    "SectionFrames",
    "SectionLawCurve",
    "SectionResultants",
    "SingularTangentError",
    "SpringLaw",
    "SuperLUSolver",
    "Tangent",
    "TipLoad",
    "__version__",
    "best_fit_rotation",
    "centerline",
    "law_strain_range",
    "rotation_vector",
    "section_curvature",
    "section_frames",
    "section_law_curve",
    "section_resultants",
    "solve_static",
    "spring_law_from_spec",
    "stiffness_references",
    "tip_wrench_forces",
]
