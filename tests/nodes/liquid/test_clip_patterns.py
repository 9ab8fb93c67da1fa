"""clip_halfspace (kept per vertex pattern) against the loop it replaced, bit for bit.

The oracle below is the clip as it was before the pattern cache (test-only code): a Python
loop over every face edge, then the cap sorted by the ``_sort_ccw`` of that time (with one
fix, marked: the cap's vertices classified as the rest are). The new clip
must give the same vertices (the same floating-point operations), faces in the same order, the
same mouth and cap, triangulation and edges, for every solid, pose, level and plane.
"""

from pathlib import Path

import numpy as np
import pytest

from liquidlab.nodes.world import geometry as geo
from liquidlab.nodes.world.rotation import rotation_from_tilt
from liquidlab.nodes.world.scene import load_scene

SCENES = Path(__file__).resolve().parents[3] / "launch" / "scenes"


# --- the oracle: the previous implementation ------------------------------------------------


def _sort_ccw_loop(verts, idx, normal):
    """The previous ``geometry._sort_ccw``."""
    p = verts[idx]
    c = p.mean(0)
    u = p[0] - c
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    ang = np.arctan2((p - c) @ v, (p - c) @ u)
    return idx[np.argsort(ang)]


def clip_halfspace_loop(poly, normal, offset):
    """The previous ``geometry.clip_halfspace``: poly ∩ {normal . x <= offset}."""
    n = np.asarray(normal, dtype=np.float64)
    V = poly.vertices
    s = V @ n - offset
    tol = geo.PLANE_EPS * max(np.ptp(V, axis=0).max() if len(V) else 0.0, 1e-300)
    if (s <= tol).all():  # the whole solid, with its top face along n as the cap: a
        return _whole(poly, n)  # brim-full cavity's liquid surface is its mouth
    if (s >= -tol).all():
        return geo.Polyhedron(np.zeros((0, 3)), (), None)
    new_verts = [V[i] for i in range(len(V))]
    cut_index = {}

    def cut(i, j):
        if abs(s[i]) <= tol:
            return i
        if abs(s[j]) <= tol:
            return j
        key = (min(i, j), max(i, j))
        if key not in cut_index:
            t = s[i] / (s[i] - s[j])
            new_verts.append(V[i] + t * (V[j] - V[i]))
            cut_index[key] = len(new_verts) - 1
        return cut_index[key]

    faces, mouth = [], None
    for fi, f in enumerate(poly.faces):
        out = []
        for k in range(len(f)):
            i, j = f[k], f[(k + 1) % len(f)]
            if s[i] <= tol:
                out.append(i)
            if (s[i] < -tol and s[j] > tol) or (s[i] > tol and s[j] < -tol):
                out.append(cut(i, j))
        out = [v for k, v in enumerate(out) if v != out[k - 1]]
        if len(set(out)) >= 3:
            if fi == poly.mouth:
                mouth = len(faces)
            faces.append(np.array(out))
    verts = np.array(new_verts)
    # The one change from the previous clip: a kept vertex is on the cap when its own row of s
    # says so. The previous clip recomputed verts[v] @ n, which can differ from that row in the
    # last bit (for a normal with more than one nonzero part), so that at the tolerance's border
    # a vertex kept as "on the plane" could be left out of the cap, a corner missing.
    on_plane = sorted({v for f in faces for v in f if v >= len(V) or abs(s[v]) <= tol} | set(cut_index.values()))
    used = sorted({v for f in faces for v in f} | set(on_plane))
    remap = -np.ones(len(verts), dtype=np.intp)
    remap[used] = np.arange(len(used))
    faces = [remap[f] for f in faces]
    verts = verts[used]
    cap = None
    if len(on_plane) >= 3:
        faces.append(_sort_ccw_loop(verts, remap[on_plane], n))
        cap = len(faces) - 1
    return geo.Polyhedron(verts, tuple(faces), mouth, cap)


def _whole(poly, n):
    """The solid as it is, its cap the mouth or else the face whose outward normal is n."""
    cap = poly.mouth
    if cap is None:
        for k, f in enumerate(poly.faces):
            p = poly.vertices[f]
            area = np.cross(p[1] - p[0], p[2] - p[0])
            if area @ n / (np.linalg.norm(area) * np.linalg.norm(n)) > 1 - 1e-9:
                cap = k
    if cap == poly.cap:
        return poly
    return geo.Polyhedron(poly.vertices, poly.faces, poly.mouth, cap)


def intersect_loop(a, b):
    """The previous ``geometry.intersect`` on the previous clip."""
    n, d = geo.planes(b)
    out = a
    for ni, di in zip(n, d):
        out = clip_halfspace_loop(out, ni, di)
        if len(out.vertices) == 0:
            break
    return geo.Polyhedron(out.vertices, out.faces, None, None, out.tris, out.edges)


# --- helpers ---------------------------------------------------------------------------------


def solids():
    """Every distinct container cavity and outer solid of the shipped scenes (body frame): the
    scenes share most of their vessels."""
    specs = [c for f in sorted(SCENES.glob("*.toml")) for c in load_scene(f).containers]
    every = [geo.cavity(s) for s in specs] + [geo.outer(s) for s in specs]
    return list({p.vertices.tobytes(): p for p in every}.values())


def posed(poly, rng, upright=False):
    """poly moved by a random tilt (none when upright) and shift (m)."""
    tilt = np.zeros(3) if upright else rng.uniform(-1.2, 1.2, 3)
    return geo.transformed(poly, rotation_from_tilt(*tilt), rng.uniform(-0.3, 0.3, 3))


def levels(s, rng):
    """Offsets (along a plane's normal) through the solid whose heights are s (V,): random ones,
    at and a rounding beside every vertex, just off it by the clip's tolerance, and outside."""
    lo, hi = s.min(), s.max()
    tol = geo.PLANE_EPS * (hi - lo)
    return np.concatenate(
        [
            rng.uniform(lo, hi, 12),
            s,
            np.nextafter(s, np.inf),
            np.nextafter(s, -np.inf),
            s + 0.1 * tol,
            s - 2 * tol,
            s + 1e-13 * (hi - lo),
            [lo - 0.01, hi + 0.01],
        ]
    )


def assert_same(got, want):
    """Bit for bit: vertices, faces (in order), mouth, cap, triangulation and edges."""
    assert got.vertices.shape == want.vertices.shape
    assert np.array_equal(got.vertices, want.vertices)
    assert len(got.faces) == len(want.faces)
    for a, b in zip(got.faces, want.faces):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    assert (got.mouth, got.cap) == (want.mouth, want.cap)
    assert got.tris.shape == want.tris.shape and np.array_equal(got.tris, want.tris)
    assert got.edges.shape == want.edges.shape and np.array_equal(got.edges, want.edges)


# --- the tests -------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_clip_below_matches_the_loop_at_any_pose_and_level(seed):
    rng = np.random.default_rng(seed)
    for solid in solids():
        for _ in range(3):
            world = posed(solid, rng, upright=seed == 0)
            for level in levels(world.vertices[:, 1], rng):
                level = float(level)
                assert_same(geo.clip_below(world, level), clip_halfspace_loop(world, (0, 1, 0), level))


@pytest.mark.parametrize("seed", range(2))
def test_side_faces_below_are_the_loop_bodys_side_faces(seed):
    """Every face but the cap and the mouth, in order; None where the body has under 2 faces."""
    rng = np.random.default_rng(50 + seed)
    for solid in solids():
        world = posed(solid, rng, upright=seed == 0)
        for level in levels(world.vertices[:, 1], rng):
            body = clip_halfspace_loop(world, (0, 1, 0), float(level))
            got = geo.side_faces_below(world, float(level))
            if len(body.faces) < 2:
                assert got is None
                continue
            want = [body.vertices[f] for k, f in enumerate(body.faces) if k not in (body.cap, body.mouth)]
            assert len(got) == len(want) and all(map(np.array_equal, got, want))


@pytest.mark.parametrize("seed", range(3))
def test_clip_halfspace_matches_the_loop_on_the_planes_of_another_solid(seed):
    """Arbitrary normals, as ``intersect`` meets them: another posed solid's face planes, each
    also moved onto, a rounding beside and the tolerance beside every vertex."""
    rng = np.random.default_rng(100 + seed)
    shapes = solids()
    for solid in shapes:
        world = posed(solid, rng)
        other = posed(shapes[rng.integers(len(shapes))], rng)
        normals, offsets = geo.planes(other)
        for n, d in zip(normals[:6], offsets[:6]):
            s = world.vertices @ n
            for offset in np.concatenate([[d], levels(s, rng)[::3]]):
                assert_same(geo.clip_halfspace(world, n, float(offset)), clip_halfspace_loop(world, n, float(offset)))


def test_clip_halfspace_matches_the_loop_at_the_tolerance_borders():
    """Vertices within roundings of the clip's tolerance: one classification (s) decides
    whether a vertex is kept, cut or on the cap."""
    rng = np.random.default_rng(7)
    for solid in solids():
        world = posed(solid, rng)
        V = world.vertices
        tol = geo.PLANE_EPS * np.ptp(V, axis=0).max()
        for _ in range(4):
            n = rng.normal(size=3)
            n /= np.linalg.norm(n)
            s = V @ n
            for v in rng.choice(len(V), 4, replace=False):
                for edge in (s[v] - tol, s[v] + tol):
                    offset = edge
                    for _ in range(6):
                        offset = np.nextafter(offset, np.inf)
                        assert_same(
                            geo.clip_halfspace(world, n, float(offset)), clip_halfspace_loop(world, n, float(offset))
                        )
                    offset = edge
                    for _ in range(6):
                        offset = np.nextafter(offset, -np.inf)
                        assert_same(
                            geo.clip_halfspace(world, n, float(offset)), clip_halfspace_loop(world, n, float(offset))
                        )


@pytest.mark.parametrize("seed", range(3))
def test_intersect_matches_the_loop(seed):
    """A posed outer solid against another posed cavity near it (the dipping solid)."""
    rng = np.random.default_rng(200 + seed)
    shapes = solids()
    for solid in shapes:
        for _ in range(2):
            a = posed(solid, rng)
            b = posed(shapes[rng.integers(len(shapes))], rng)
            b = geo.transformed(b, np.eye(3), a.vertices.mean(0) - b.vertices.mean(0) + rng.uniform(-0.05, 0.05, 3))
            assert_same(geo.intersect(a, b), intersect_loop(a, b))
            assert_same(geo.intersect(a, b, geo.planes(b)), intersect_loop(a, b))


def test_the_trivial_clips():
    """Nothing above: the solid itself, its mouth the cap; nothing below: no vertices, no faces."""
    world = posed(solids()[0], np.random.default_rng(3))
    y = world.vertices[:, 1]
    whole = geo.clip_below(world, float(y.max()) + 1e-3)
    assert_same(whole, clip_halfspace_loop(world, (0, 1, 0), float(y.max()) + 1e-3))
    assert whole.cap == world.mouth
    empty = geo.clip_below(world, float(y.min()) - 1e-3)
    assert_same(empty, clip_halfspace_loop(world, (0, 1, 0), float(y.min()) - 1e-3))
    assert len(empty.vertices) == 0 and empty.faces == ()


def test_a_filling_cup_builds_one_recipe():
    """A cup filling in place (level rising in small steps at a fixed pose): the clip's
    bookkeeping is done once, each tick only computes the cut points and the cap."""
    for solid in solids()[:3]:
        local = geo.Polyhedron(solid.vertices, solid.faces, solid.mouth)  # a fresh cache
        world = geo.transformed(local, rotation_from_tilt(0.2, 0.0, 0.1), np.zeros(3))
        y = np.unique(world.vertices[:, 1])
        k = np.argmax(np.diff(y))  # the widest band between vertex heights
        band = y[k] + (y[k + 1] - y[k]) * np.linspace(0.1, 0.9, 40)
        for level in band:
            assert_same(geo.clip_below(world, float(level)), clip_halfspace_loop(world, (0, 1, 0), float(level)))
        assert len(geo._recipes(world)) == 1
        # the transformed copies share it: the same pattern at another place finds it
        moved = geo.transformed(local, rotation_from_tilt(0.2, 0.0, 0.1), np.ones(3))
        geo.clip_below(moved, float(band[20]) + 1.0)
        assert len(geo._recipes(world)) == 1


def test_the_recipes_kept_stay_bounded():
    rng = np.random.default_rng(11)
    solid = max(solids(), key=lambda p: len(p.vertices))
    local = geo.Polyhedron(solid.vertices, solid.faces, solid.mouth)
    for _ in range(600):
        world = posed(local, rng)
        y = world.vertices[:, 1]
        geo.clip_below(world, float(rng.uniform(y.min(), y.max())))
        assert len(geo._recipes(world)) <= geo.CLIP_RECIPE_LIMIT
        assert all(len(r.bodies) <= geo.CLIP_BODY_LIMIT for r in geo._recipes(world).values())


def test_sort_ccw_matches_the_previous_one():
    """The cap's order (and the hull faces' order) as the previous ``_sort_ccw`` gave it."""
    rng = np.random.default_rng(5)
    for _ in range(300):
        k = int(rng.integers(3, 40))
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        e1 = np.cross(n, rng.normal(size=3))
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n, e1)
        a = np.sort(rng.uniform(0, 2 * np.pi, k))
        r = rng.uniform(0.01, 0.5)
        verts = (
            rng.normal(size=3)
            + r * (np.cos(a)[:, None] * e1 + np.sin(a)[:, None] * e2)
            + rng.normal(size=(k, 3)) * 1e-15
        )
        idx = rng.permutation(k).astype(np.intp)
        assert np.array_equal(geo._sort_ccw(verts, idx, n), _sort_ccw_loop(verts, idx, n))
