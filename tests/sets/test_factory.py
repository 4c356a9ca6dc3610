"""make_set: every documented form, and a clear error for a key that no form has."""

import pytest

from nnltl.errors import SpecError
from nnltl.sets import Box, Ellipsoid, Polytope, Zonotope, make_set


@pytest.mark.parametrize(
    "spec, kind",
    [
        ({"type": "box", "lo": [0, 0], "hi": [1, 1]}, Box),
        ({"type": "box", "center": [0, 0], "radius": 0.5}, Box),
        ({"type": "ellipsoid", "center": [0, 0], "shape": [1, 1]}, Ellipsoid),
        ({"type": "zonotope", "center": [0, 0], "generators": [[1, 0], [0, 1]]}, Zonotope),
        ({"type": "polytope", "H": [[1, 0], [-1, 0], [0, 1], [0, -1]], "h": [1, 1, 1, 1]}, Polytope),
    ],
)
def test_every_form_builds_its_set(spec, kind):
    assert isinstance(make_set(spec), kind)


@pytest.mark.parametrize(
    "spec, extra",
    [
        ({"type": "box", "lo": [0, 0], "hi": [1, 1], "radius": 2}, "radius"),  # a typo or a leftover of another form
        ({"type": "box", "lo": [0, 0], "hi": [1, 1], "center": [0, 0], "radius": 1}, "center, radius"),
        ({"type": "ellipsoid", "center": [0, 0], "shape": [1, 1], "lo": [0, 0]}, "lo"),
    ],
)
def test_a_key_no_form_has_is_refused_not_ignored(spec, extra):
    with pytest.raises(SpecError, match=f"has no key\\(s\\) {extra}$"):
        make_set(spec)


def test_a_set_without_a_complete_form_names_the_forms():
    with pytest.raises(SpecError, match="expected type=box with lo/hi or center/radius"):
        make_set({"type": "box", "lo": [0, 0]})
