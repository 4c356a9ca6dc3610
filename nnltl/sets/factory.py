"""Build a set from its config mapping: {type: box, lo, hi} | {type: box, center, radius} |
{type: ellipsoid, center, shape} | {type: zonotope, center, generators (n x p)} | {type: polytope, H, h} (H x <= h)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from nnltl.errors import SpecError

if TYPE_CHECKING:
    from nnltl.sets.base import ConvexSet

# The keys of each way to write a set, by type.
FORMS: dict[str, tuple[tuple[str, ...], ...]] = {
    "box": (("lo", "hi"), ("center", "radius")),
    "ellipsoid": (("center", "shape"),),
    "zonotope": (("center", "generators"),),
    "polytope": (("H", "h"),),
}


def make_set(spec: Mapping[str, Any]) -> ConvexSet:
    from nnltl.sets.base import Box
    from nnltl.sets.ellipsoid import Ellipsoid
    from nnltl.sets.polytope import Polytope
    from nnltl.sets.zonotope import Zonotope

    kind = str(spec.get("type", "")).lower()
    keys = set(spec.keys()) - {"type"}
    for form in FORMS.get(kind, ()):
        if set(form) <= keys and keys - set(form):
            raise SpecError(
                f"set {dict(spec)}: {'an' if kind[0] in 'aeiou' else 'a'} {kind} given by {'/'.join(form)} has no key(s) "
                f"{', '.join(sorted(map(str, keys - set(form))))}"
            )
    try:
        if kind == "box" and {"lo", "hi"} <= keys:
            return Box(list(spec["lo"]), list(spec["hi"]))
        if kind == "box" and {"center", "radius"} <= keys:
            radius = spec["radius"]
            return Box.from_center(list(spec["center"]), list(radius) if hasattr(radius, "__len__") else radius)
        if kind == "ellipsoid" and {"center", "shape"} <= keys:
            shape = spec["shape"]
            shape = [list(row) if hasattr(row, "__len__") else row for row in shape]
            return Ellipsoid(list(spec["center"]), shape)
        if kind == "zonotope" and {"center", "generators"} <= keys:
            return Zonotope(list(spec["center"]), [list(row) for row in spec["generators"]])
        if kind == "polytope" and {"H", "h"} <= keys:
            return Polytope([list(row) for row in spec["H"]], list(spec["h"]))
    except (TypeError, ValueError) as exc:
        raise SpecError(f"malformed {kind or 'set'} {dict(spec)}: {exc}") from None
    raise SpecError(
        f"cannot read set {dict(spec)}: expected type=box with lo/hi or center/radius, type=ellipsoid with center/shape, type=zonotope with center/generators, or type=polytope with H/h"
    )
