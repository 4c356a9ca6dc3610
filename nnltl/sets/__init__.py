"""Set types: every initial set and reach set is a ConvexSet with an exact support function."""

from nnltl.sets.base import Box, ConvexSet
from nnltl.sets.ellipsoid import Ellipsoid
from nnltl.sets.factory import make_set
from nnltl.sets.polytope import Polytope
from nnltl.sets.union import ZonotopeUnion
from nnltl.sets.zonotope import Zonotope

__all__ = ["Box", "ConvexSet", "Ellipsoid", "Polytope", "Zonotope", "ZonotopeUnion", "make_set"]
