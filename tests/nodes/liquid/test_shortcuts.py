"""The tick's hot-path shortcuts against the plain computation they replace, bit for bit.

Kept clip patterns and section crossings (per vertex pattern, shared by transformed copies),
kept world planes of the bodies (per pose), the particle tick on the few segments near a wall,
the padded-flux Laplacian, the ripple mask kept when its raster does not change, and the
model's kept sections and Python-float container velocities: each is compared with the
computation it shortcuts, done from scratch.
"""

import copy

import numpy as np
import pytest

from liquidlab.nodes.liquid import collide as cl
from liquidlab.nodes.liquid import model as model_module
from liquidlab.nodes.liquid import ripples as rp
from liquidlab.nodes.liquid.containers import Container
from liquidlab.nodes.liquid.model import LiquidModel
from liquidlab.nodes.liquid.particles import CAPTURE, DEFLECT, Capture, _bounce, _carried, advance
from liquidlab.nodes.world import geometry as g
from liquidlab.nodes.world.rotation import rotation_from_tilt
from liquidlab.nodes.world.scene import load_scene

SHAPES = ["prism", "frustum", "box", "hull"]


def _fresh(poly: g.Polyhedron) -> g.Polyhedron:
    """The same solid with nothing kept: its clip patterns and crossings are found afresh."""
    return g.Polyhedron(poly.vertices.copy(), poly.faces, poly.mouth, poly.cap)


def _heights(poly, rng, n=12):
    """Heights through the solid, its vertex heights exactly among them, and beyond it."""
    ys = poly.vertices[:, 1]
    return np.concatenate([rng.uniform(ys.min() - 0.01, ys.max() + 0.01, n), ys[:4]])


@pytest.mark.parametrize("limit", [g.CLIP_MEMO_LIMIT, 2])
@pytest.mark.parametrize("shape", SHAPES)
def test_kept_clip_patterns_and_crossings_give_the_fresh_volume_and_section(shape, limit, shape_specs, monkeypatch):
    monkeypatch.setattr(g, "CLIP_MEMO_LIMIT", limit)  # 2: the memo is cleared often
    rng = np.random.default_rng(12)
    for body in (g.cavity(shape_specs[shape]), g.outer(shape_specs[shape])):
        for _ in range(15):
            # transformed copies share what is kept; a few upright, as a filling cup is
            R = np.eye(3) if rng.random() < 0.3 else rotation_from_tilt(*rng.uniform(-1.2, 1.2, 3))
            poly = g.transformed(body, R, rng.uniform(-0.1, 0.1, 3))
            for y in _heights(poly, rng):
                for _ in range(2):  # the second one finds it kept
                    fresh = _fresh(poly)
                    assert g.volume_area_below(poly, y) == g.volume_area_below(fresh, y)
                    assert np.array_equal(g.section(poly, y), g.section(fresh, y))
        assert body.shared["clip"] and len(body.shared["clip"]) <= limit


def _step_terms(r: rp.Ripples, depth: float, gravity: float) -> tuple:
    """A ripple tick's substeps, c² and damping, the face masks fx, fz and the box's views u, v."""
    c = min(np.sqrt(max(gravity * depth, 0.0)), rp.MAX_SPEED)
    subs = max(1, int(np.ceil(c * r.dt / r.d / rp.COURANT)))
    c2 = (c * r.dt / subs / r.d) ** 2
    gamma = 1.0 - rp.DECAY_PER_TICK ** (2.0 / subs)  # the amplitude kept per tick is DECAY_PER_TICK
    m = r._maskf[r._box]
    fx, fz = m[:, 1:] * m[:, :-1], m[1:, :] * m[:-1, :]
    u, v = r.u[r._box], r.v[r._box]
    return subs, c2, gamma, fx, fz, u, v


def _end_tick(r: rp.Ripples, u: np.ndarray, v: np.ndarray, tilt) -> None:
    """The end of a ripple tick, as the model does it: count, recentre, go still when quiet."""
    r._ticks += 1
    if r._ticks % rp.CHECK_EVERY == 0:
        r._recentre()
        if np.abs(u - tilt).max() < rp.STILL_U and np.abs(v).max() < rp.STILL_V:
            u[:] = tilt
            v[:] = 0.0
            r.still = True


def _reference_step(r: rp.Ripples, depth: float, gravity: float) -> None:
    """Ripples.step as first written: the Laplacian built by four updates of a zeroed array."""
    if r.still:
        return
    subs, c2, gamma, fx, fz, u, v = _step_terms(r, depth, gravity)
    tilt = r.tilt[r._box]
    u -= tilt
    for _ in range(subs):
        gx = (u[:, 1:] - u[:, :-1]) * fx
        gz = (u[1:, :] - u[:-1, :]) * fz
        lap = np.zeros(u.shape)
        lap[:, :-1] += gx
        lap[:, 1:] -= gx
        lap[:-1, :] += gz
        lap[1:, :] -= gz
        lap *= c2
        v += lap
        v *= 1.0 - gamma
        u += v
    u += tilt
    _end_tick(r, u, v, tilt)


@pytest.mark.parametrize("shape", ["prism", "frustum"])
def test_the_padded_flux_laplacian_steps_as_the_four_update_form(shape, shape_specs):
    spec = shape_specs[shape]
    centre, radius = g.enclosing_sphere(spec)
    cav = g.cavity(spec)
    fast = rp.Ripples(0.003, radius, 1 / 120)
    fast.set_surface(centre, 0.05, 0, lambda: g.section(cav, 0.05))
    plain = copy.deepcopy(fast)
    rng = np.random.default_rng(8)
    for n in range(400):
        depth = 0.1 if n < 200 else 0.4  # 0.4: two substeps at this spacing
        if n % 40 == 0:
            k = 15
            pts = np.column_stack([rng.uniform(-0.04, 0.04, k), np.zeros(k), rng.uniform(-0.04, 0.04, k)])
            accel = np.array([rng.normal(), 0.0, rng.normal()])
            for r in (fast, plain):
                r.excite_drops(pts, np.full(k, 1e-7))
                r.set_acceleration(accel, 9.81, depth)
        fast.step(depth, 9.81)
        _reference_step(plain, depth, 9.81)
        assert np.array_equal(fast.u, plain.u) and np.array_equal(fast.v, plain.v)
    assert np.abs(fast.u).max() > 1e-7


def test_a_raster_that_did_not_change_is_kept_as_setting_it_again_would(shape_specs):
    """The cup filling: its level climbs the sloping walls, the section grows, the raster
    mostly stays. Against a twin that always sets the mask (the plain computation)."""
    spec = shape_specs["frustum"]
    centre, radius = g.enclosing_sphere(spec)
    cav = g.transformed(g.cavity(spec), np.eye(3), [0.01, 0.2, 0.0])
    kept, plain = (rp.Ripples(0.003, radius, 1 / 120) for _ in range(2))
    plain._apply_mask = plain._set_mask
    rng = np.random.default_rng(9)
    sets = []
    set_mask = kept._set_mask
    kept._set_mask = lambda m: (sets.append(1), set_mask(m))
    levels = 0.2 + np.linspace(0.005, 0.1, 300)
    for n, y in enumerate(levels):
        pts = np.column_stack([rng.uniform(-0.02, 0.02, 5) + 0.01, np.full(5, y), rng.uniform(-0.02, 0.02, 5)])
        for r in (kept, plain):
            r.set_surface(centre + [0.01, 0.2, 0.0], y, 0, lambda y=y: g.section(cav, y))
            if n % 10 == 0:
                r.excite_drops(pts, np.full(5, 1e-7))
            r.step(y - 0.2, 9.81)
        assert np.array_equal(kept.mask, plain.mask)
        assert np.array_equal(kept.u, plain.u) and np.array_equal(kept.v, plain.v)
    assert 0 < len(sets) < 0.5 * len(levels)  # mostly kept, sometimes set


def _pose(R, t, R_prev, t_prev, level, c):
    return cl.BodyPose(R, t, R_prev, t_prev, level, t + R @ c.centre_b)


def test_kept_world_planes_follow_every_pose_change(scene_file):
    """Bodies still, moving, moving back to a pose seen two poses ago, or teleporting: the
    planes kept per pose set and the hits found with them equal those made afresh."""
    lab = load_scene(scene_file("lab"))
    cs = [Container(c, 1 / 120) for c in lab.containers]
    planes = cl.stack([c.body for c in cs])
    rng = np.random.default_rng(13)
    Ts = [rng.normal(0, 0.03, 3) for _ in range(3)]
    Rs = [rotation_from_tilt(*rng.normal(0, 0.4, 3)) for _ in range(3)]
    tank = (np.eye(3), np.array([0.0, 0.004, 0.0]))
    prev = (Rs[0], Ts[0])
    for tick in range(60):
        k = [0, 1, 0, 2, 2, 1][tick % 6]  # revisits and repeats
        now = (Rs[k], Ts[k] + [0, 0.1, 0]) if tick % 7 else (Rs[k], Ts[k].copy())
        poses = [_pose(*tank, *tank, 0.1, cs[0]), _pose(*now, *prev, now[1][1] + 0.03, cs[1])]
        p0 = rng.normal(0, 0.08, (500, 3)) + [0, 0.1, 0]
        p1 = p0 + rng.normal(0, 0.01, (500, 3))
        got = cl.hits(planes, poses, p0, p1)
        fresh = cl.hits(cl.stack([c.body for c in cs]), poses, p0, p1)
        for a, b in zip((got.t, got.kind, got.body, got.face), (fresh.t, fresh.kind, fresh.body, fresh.face)):
            assert np.array_equal(a, b)
        for use_prev in (True, False):
            kept = cl._posed_planes(planes, poses, use_prev)
            made = cl._world_planes(
                planes["n"],
                planes["d_cavity"],
                np.stack([q.R_prev if use_prev else q.R for q in poses]),
                np.stack([q.t_prev if use_prev else q.t for q in poses]),
            )
            assert all(np.array_equal(x, y) for x, y in zip(kept, made))
        assert len(planes["posed cavity"]) <= 2 and len(planes["posed box"]) <= 2
        prev = now


def _reference_advance(ps, bodies, poses, floor_y, dt, gravity, planes):
    """particles.advance as first written: full per-particle hits, boolean masks, copies."""
    g_ = np.array([0.0, -gravity, 0.0])
    p0 = ps.pos
    p1 = 2.0 * p0 - ps.prev + g_ * dt * dt
    alive = np.ones(len(ps), bool)
    captures = []
    h = cl.hits(planes, poses, p0, p1)
    kinds = np.bincount(h.kind, minlength=3)
    new_prev = p0.copy()
    ev = np.flatnonzero(h.kind)
    body, kind = h.body[ev], h.kind[ev]
    for k in sorted(set(body.tolist())):
        pose = poses[k]
        cap = ev[(body == k) & (kind == CAPTURE)]
        if len(cap):
            start = _carried(p0[cap], pose)
            pts = start + h.t[cap, None] * (p1[cap] - start)
            captures.append(Capture(int(k), pts, ps.volume[cap], ps.colour[cap], ps.source[cap], ps.origin[cap]))
            alive[cap] = False
        bnc = ev[(body == k) & (kind == DEFLECT)]
        if len(bnc):
            pos, vel = _bounce(p0[bnc], p1[bnc], h.t[bnc], bodies[k], h.face[bnc], pose, dt)
            p1[bnc] = pos
            new_prev[bnc] = pos - vel * dt + 0.5 * g_ * dt * dt
    ps.pos, ps.prev = p1, new_prev
    below = alive & (ps.pos[:, 1] < floor_y)
    removed = float(ps.volume[below].sum())
    for name in ("pos", "prev", "colour", "volume", "source"):
        setattr(ps, name, getattr(ps, name)[alive & ~below])
    return captures, removed, kinds


def test_the_particle_tick_and_the_models_kept_values_match_the_plain_ones(scene_file, monkeypatch, cup_pose):
    """The lab with its tap and the cup looping through filling, pouring, dipping and spilling:
    every tick's advance equals the plain one on a copy of the particles, and the model's kept
    sections and container velocities equal those computed afresh."""
    checked = {"ticks": 0, "kinds": np.zeros(3, int)}

    def both(ps, bodies, poses, floor_y, dt, gravity, planes=None, push=None):
        assert push is None  # the lab has no air_spread
        twin = copy.deepcopy(ps)
        want = _reference_advance(twin, bodies, poses, floor_y, dt, gravity, planes)
        got = advance(ps, bodies, poses, floor_y, dt, gravity, planes)
        assert got[1] == want[1] and len(got[0]) == len(want[0])
        for a, b in zip(got[0], want[0]):
            assert a.container == b.container
            for f in ("positions", "volume", "colour", "source"):
                assert np.array_equal(getattr(a, f), getattr(b, f))
        for f in ("pos", "prev", "colour", "volume", "source"):
            assert np.array_equal(getattr(ps, f), getattr(twin, f)) and getattr(ps, f).dtype == getattr(twin, f).dtype
        checked["ticks"] += 1
        checked["kinds"] += want[2]
        return got

    monkeypatch.setattr(model_module, "advance", both)
    model = LiquidModel(load_scene(scene_file("lab")))
    for tick in range(1200):
        model.set_pose("cup", *cup_pose(tick))
        model.step()
        for c in model._list:
            for outer in (False, True):
                poly = c.outer() if outer else c.cavity()
                assert np.array_equal(model._section(c, c.level_y, outer), g.section(_fresh(poly), c.level_y))
            assert model._velocity[c.name] == ((c.t - c.t_prev) / model.dt).tolist()
    # every tick had particles in flight; captures and bounces both happened
    assert checked["ticks"] == 1200 and checked["kinds"][CAPTURE] > 1000 and checked["kinds"][DEFLECT] > 0


# --- the flat ripple step, the kept volume below, the collision test's fewer operations -------


def _strided_step(r: rp.Ripples, depth: float, gravity: float) -> None:
    """Ripples.step as it was before the flat copies: the padded-flux form on the box's
    strided 2-D views (u, v and the fluxes); recentring and the stillness test as it does."""
    subs, c2, gamma, fx, fz, u, v = _step_terms(r, depth, gravity)
    tilt = r.tilt[r._box]
    u -= tilt
    h, w = u.shape
    px, pz = np.zeros((h, w + 1)), np.zeros((h + 1, w))
    gx, gz, lap = px[:, 1:-1], pz[1:-1, :], np.zeros((h, w))
    for _ in range(subs):
        np.subtract(u[:, 1:], u[:, :-1], out=gx)
        gx *= fx
        np.subtract(u[1:, :], u[:-1, :], out=gz)
        gz *= fz
        np.subtract(px[:, 1:], px[:, :-1], out=lap)
        lap += pz[1:, :]
        lap -= pz[:-1, :]
        lap *= c2
        v += lap
        v *= 1.0 - gamma
        u += v
    u += tilt
    _end_tick(r, u, v, tilt)


def _masks(n, rng):
    """Masks (n, n) for the step: a disc with holes, one row, one column, one cell, a ring."""
    j, i = np.mgrid[:n, :n]
    disc = (i - n / 2) ** 2 + (j - n / 2) ** 2 < (0.4 * n) ** 2
    holes = disc & (rng.random((n, n)) > 0.1)
    row, col, cell = (np.zeros((n, n), bool) for _ in range(3))
    row[n // 2, 3 : n - 5] = True
    col[2 : n - 1, n // 3] = True
    cell[4, 7] = True
    ring = disc & ((i - n / 2) ** 2 + (j - n / 2) ** 2 > (0.25 * n) ** 2)
    return [holes, row, col, cell, ring]


def test_the_flat_ripple_step_is_the_strided_one_bit_for_bit():
    """Cell for cell, bit for bit (the sign of a zero too: masked cells may hold -0.0 after a
    mask shrinks), for boxes of one row, one column and one cell and masks with holes; one and two
    substeps."""
    rng = np.random.default_rng(21)
    for mask in _masks(rp.Ripples(0.003, 0.033, 1 / 120).n, rng):
        flat = rp.Ripples(0.003, 0.033, 1 / 120)
        flat._set_mask(np.ones((flat.n, flat.n), bool))
        for _ in range(3):  # ripples everywhere, then the mask: -0.0 where u, v were < 0
            k = 20
            pts = np.column_stack([rng.uniform(0, 0.069, k), np.zeros(k), rng.uniform(0, 0.069, k)])
            flat.excite_drops(pts, np.full(k, 1e-7))
            flat.step(0.1, 9.81)
        flat._set_mask(mask)
        # u *= mask leaves -0.0 where u was < 0 (the recentring may flip it): some for sure
        neg = ~mask & (rng.random(mask.shape) < 0.5)
        flat.u[neg], flat.v[neg] = -0.0, -0.0
        plain = copy.deepcopy(flat)
        for n in range(60):
            depth = 0.1 if n < 30 else 0.4  # 0.4: two substeps
            flat.step(depth, 9.81)
            _strided_step(plain, depth, 9.81)
            assert flat.u.tobytes() == plain.u.tobytes() and flat.v.tobytes() == plain.v.tobytes()
        assert np.abs(flat.u[mask]).max() > 0 or mask.sum() == 1  # one cell: zero mean
        # the pad cells stay exact +0 (the next box of this shape reuses them)
        assert not flat._cells[0][:, -1].any() and not np.signbit(flat._cells[0][:, -1]).any()


@pytest.mark.parametrize("shape", SHAPES)
def test_the_kept_volume_below_is_the_one_computed(shape, shape_specs):
    """Heights asked again and again, in runs and alternating, +0.0 and -0.0 among them: each
    answer equals the computation on a solid with nothing kept, bit for bit."""
    rng = np.random.default_rng(22)
    poly = g.transformed(
        g.cavity(shape_specs[shape]), rotation_from_tilt(0.3, 0.2, 0.0), [0.0, -0.02, 0.0]
    )  # the plane Y = 0 cuts it
    heights = list(_heights(poly, rng)) + [0.0, -0.0, 0.0, -0.0]
    asked = [heights[k] for k in rng.integers(0, len(heights), 200)] + heights + heights[::-1]
    for y in asked:
        got = g.volume_area_below(poly, y)
        want = g._volume_area_below(_fresh(poly), y)
        assert [v.hex() for v in got] == [v.hex() for v in want]
        assert poly.memo["below"][0] == float(y).hex()
    assert g.volume_below(poly, 0.0) == g._volume_area_below(_fresh(poly), 0.0)[0]


def _distance_pairs(rng, shape):
    """Signed distances s0, s1 (shape) with many parallel planes (s1 == s0), zeros,
    subnormals, and neighbours one ulp apart: where t = s0 / (s0 - s1) is largest."""
    pool = np.array([0.0, -0.0, 5e-324, -5e-324, 1e-310, -1e-310, 1e-9, -1e-9, 0.3, -0.3, 1e3])
    s0 = np.where(rng.random(shape) < 0.5, rng.choice(pool, shape), rng.normal(0, 0.01, shape))
    kind = rng.integers(0, 4, shape)
    s1 = np.select(
        [kind == 0, kind == 1, kind == 2],
        [s0, np.nextafter(s0, np.inf), rng.choice(pool, shape)],
        rng.normal(0, 0.01, shape),
    )
    return s0, s1


def test_parallel_misses_are_found_from_the_quotient_as_from_the_signs():
    """t == +inf is (s0 - s1 == 0) & (s0 > 0) for finite s0, s1: the clip's entry and the
    liquid's entry and exit equal those of the sign test they replace."""
    rng = np.random.default_rng(23)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for _ in range(20):
            s0, s1 = _distance_pairs(rng, (2, 10, 2, 30))
            den = s0 - s1
            assert np.array_equal(s0 / den == np.inf, (den == 0) & (s0 > 0))
            te, tx, t_in, t_out = cl._clip(s0, s1)
            want = np.where(den > 0, s0 / den, -np.inf).max(-3)
            want[((den == 0) & (s0 > 0)).any(-3)] = np.inf
            assert np.array_equal(te, want) and np.array_equal(tx, t_out.min(-3))
            ce, cx = rng.uniform(-0.5, 1.5, (2, 2, 30))
            l0, l1 = _distance_pairs(rng, (2, 30))
            li, lo = cl._liquid(ce, cx, l0, l1)
            dl = l0 - l1
            want = np.maximum(ce, np.where(dl > 0, l0 / dl, -np.inf))
            want[(dl == 0) & (l0 > 0)] = np.inf
            assert np.array_equal(li, want)
            assert np.array_equal(lo, np.minimum(cx, np.where(dl < 0, l0 / dl, np.inf)))


def test_the_rim_bound_is_the_tolerance_or_the_mouth(scene_file):
    """x <= rim_tol (inf on a body's mouth plane) is (x <= INSIDE_EPS) | is_mouth for every
    non-NaN x, as the rim test once wrote it."""
    lab = load_scene(scene_file("lab"))
    planes = cl.stack([Container(c, 1 / 120).body for c in lab.containers])
    F, B = planes["d_cavity"].shape
    is_mouth = (np.arange(F)[:, None] == planes["mouth"][:, 0][None, :])[:, :, None]
    rng = np.random.default_rng(24)
    x = np.concatenate(
        [
            rng.normal(0, 1e-8, (F, B, 40)),
            rng.normal(0, 0.1, (F, B, 40)),
            np.broadcast_to([[[np.inf, -np.inf, 1e300, cl.INSIDE_EPS, 0.0]]], (F, B, 5)),
        ],
        2,
    )
    assert np.array_equal(x <= planes["rim_tol"], (x <= cl.INSIDE_EPS) | is_mouth)


def test_receiving_clips_the_mix_as_np_clip(shape_specs):
    """The mixed colour is np.clip's, for mixes that round past [0, 1] and for NaN."""
    rng = np.random.default_rng(25)
    c = Container(shape_specs["prism"], 1 / 120)
    for colour in [*rng.uniform(-0.2, 1.2, (30, 4)), [1.0, 1.0, 0.0, np.nan]]:
        before, volume = c.colour.copy(), c.volume
        added = rng.uniform(1e-9, 1e-4)
        c.receive(added, colour)
        want = np.clip((before * volume + np.asarray(colour) * added) / (volume + added), 0.0, 1.0)
        assert c.colour.tobytes() == want.tobytes()
        c.colour = np.nan_to_num(c.colour)


@pytest.mark.parametrize("shape", SHAPES)
def test_the_pour_start_and_bounds_kept_are_the_ones_computed(shape, shape_specs):
    """Moves, turns, an unchanged pose sent again and still spells: every tick's pour start
    equals the one computed afresh, bit for bit (a moving tick's is never kept: it has the
    rim's velocity), and the kept height bounds those of the cavity moved afresh."""
    rng = np.random.default_rng(26)
    c = Container(shape_specs[shape], 1 / 120)
    R, t = c.R, c.t
    for tick in range(120):
        step = tick % 10
        if step == 0:
            R = rotation_from_tilt(*rng.uniform(-1.5, 1.5, 3))
            t = t + rng.normal(0, 0.01, 3)
        elif step == 3:
            t = t + rng.normal(0, 0.01, 3)  # a move without a turn
        if step in (0, 3, 5):
            c.set_pose(t, R)  # at 5: the same pose again
        c.begin_tick()
        got, want = c.pour_start(), c._pour_start()
        assert all(a.tobytes() == b.tobytes() for a, b in zip(got, want))
        assert c.moved == (step in (0, 3)) and not got[0].flags.writeable
        if not c.moved:
            assert np.array_equal(c.point_velocity(c.lips_b[0]), np.zeros(3))
        ys = g.transformed(c.cavity_b, c.R, c.t).vertices[:, 1]  # the kept bounds too
        assert c.bounds_y() == (ys.min(), ys.max())


@pytest.mark.parametrize("scene_name", ["lab", "hull", "frustum"])
def test_the_broad_phase_changes_no_hit_and_sets_the_far_segments_aside(scene_file, scene_name):
    """Bodies turning and moving between ticks (every other tick by up to a radian), segments
    near them, through them and far away: the hits with the boxes' broad phase are those of
    every segment tested against every plane (the bodies without boxes), and on a smooth tick
    the far ones never reach the plane tests."""
    from dataclasses import replace

    cs = [Container(c, 1 / 120) for c in load_scene(scene_file(scene_name)).containers]
    boxed, bare = cl.stack([c.body for c in cs]), cl.stack([replace(c.body, box=None) for c in cs])
    rng = np.random.default_rng(7)
    for tick in range(40):
        poses = []
        smooth = tick % 2 == 1
        for c in cs:
            tilt_prev = rng.normal(0, 0.5, 3)
            R_prev = rotation_from_tilt(*tilt_prev)
            R = rotation_from_tilt(*(tilt_prev + rng.normal(0, 0.05 if smooth else 0.5, 3)))
            t_prev = rng.normal(0, 0.05, 3)
            t = t_prev + rng.normal(0, 0.02, 3)
            poses.append(_pose(R, t, R_prev, t_prev, t[1] + rng.uniform(0, 0.06), c))
        near = rng.normal(0, 0.12, (400, 3)) + [0, 0.05, 0]
        far = rng.uniform(-1, 1, (100, 3)) + [0, 3.0, 0]
        p0 = np.concatenate([near, far])
        p1 = p0 + rng.normal(0, 0.03, p0.shape)
        got, full = cl.hits(boxed, poses, p0, p1), cl.hits(bare, poses, p0, p1)
        for a, b in zip((got.t, got.kind, got.body, got.face), (full.t, full.kind, full.body, full.face), strict=True):
            assert np.array_equal(a, b), tick
        kept = cl._broad(boxed, poses, p0, p1)
        assert len(kept) < 400
        if smooth:
            assert not np.isin(np.arange(400, 500), kept).any(), tick
    assert (full.kind != cl.NONE).any(), "some segments do hit"
