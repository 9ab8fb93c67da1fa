"""Input checks: the outline distance used to reject inflows outside a container."""

import numpy as np
import pytest
from matplotlib.path import Path

from liquidlab.nodes.colour.checks import InflowError, Outline, points
from liquidlab.nodes.world.checks import number, vector


def test_outline_distance_is_zero_inside_and_the_edge_distance_outside():
    poly = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.5, 0.4], [0.0, 1.0]])  # concave
    outline = Outline(poly)
    rng = np.random.default_rng(5)
    for x, z in rng.uniform(-0.5, 1.5, size=(300, 2)):
        inside = Path(poly).contains_point((x, z))
        # Brute force: the nearest of 2000 points along each edge.
        t = np.linspace(0, 1, 2000)[:, None]
        edges = [poly[k] + t * (poly[(k + 1) % 5] - poly[k]) for k in range(5)]
        nearest = min(np.linalg.norm(e - [x, z], axis=1).min() for e in edges)
        got = outline.distance(x, z)
        if inside:
            assert got == 0.0
        else:
            assert got == pytest.approx(nearest, abs=1e-3)


def test_checks_name_the_field_and_the_reason():
    with pytest.raises(InflowError, match="volume: must be finite"):
        number(float("inf"), "volume", InflowError)
    with pytest.raises(InflowError, match="volume: expected a number, got bool"):
        number(True, "volume", InflowError)
    with pytest.raises(InflowError, match=r"colour: expected 4 numbers, got shape \(2,\)"):
        vector([1, 2], 4, "colour", InflowError)
    with pytest.raises(InflowError, match=r"section: expected shape \(K, 3\)"):
        points(np.zeros((3, 2)), "section", InflowError)
    assert points([], "section", InflowError).shape == (0, 3)
