"""The exact reference itself: its Laplacian against a brute-force construction."""

import numpy as np

from liquidlab.nodes.colour.reference import exact, graph_laplacian


def brute_force_laplacian(mask, layers):
    """Dense L by looping over every pair of cells: 1 for face neighbours, -degree on the diagonal."""
    ny, nx = mask.shape
    cells = [(k, j, i) for k in range(layers) for j in range(ny) for i in range(nx) if mask[j, i]]
    index = {c: n for n, c in enumerate(cells)}
    dense = np.zeros((len(cells), len(cells)))
    for (k, j, i), n in index.items():
        for dk, dj, di in [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]:
            m = index.get((k + dk, j + dj, i + di))
            if m is not None:
                dense[n, m] = 1.0
                dense[n, n] -= 1.0
    return dense


def test_graph_laplacian_matches_brute_force_on_an_irregular_mask():
    mask = np.array([[1, 1, 0, 1], [0, 1, 1, 1], [1, 0, 1, 0]], dtype=bool)
    laplacian, active = graph_laplacian(mask, layers=2)
    assert np.array_equal(laplacian.toarray(), brute_force_laplacian(mask, 2))
    assert active.size == 2 * mask.sum()


def test_exact_of_a_constant_is_the_constant_and_of_a_pair_is_the_two_cell_solution():
    # Two isolated 2-cell lines: u' = L u gives u0 -> mean + (u0 - mean) exp(-2t).
    mask = np.array([[1, 1, 0, 1, 1]], dtype=bool)
    u = np.zeros((1, 1, 1, 5))
    u[0, 0, 0, :2] = [1.0, 0.0]
    u[0, 0, 0, 3:] = 2.0
    out = exact(u, mask, 0.3)
    expected_first = 0.5 + 0.5 * np.exp(-0.6)
    assert np.allclose(out[0, 0, 0], [expected_first, 1 - expected_first, 0, 2, 2], atol=1e-12)
