"""Stress of the liquid and colour models without processes: long random runs, any D', stalls.

A seeded random schedule moves, tilts, turns upside down, teleports and dips the held cup;
wall-clock frames stall at random (a :class:`FixedStepper` catches up, and the colour node
sometimes gets only the last state of the burst); faucets run up to ten times the default;
containers start empty or brim-full; D' = D dt / d^2 is swept from 0 to 100. After every frame
(every ``LIQUIDLAB_STRESS_CHECK_EVERY`` ticks in the long form) every invariant of
``stress_lab.problems`` must hold: the ledger balances to 1e-9 of initial + poured; each
container's colour weight is N times its volume to 1e-5 relative plus 1e-6 of all the liquid
in containers (float32 round-off that transfers carry); pigment is >= 0 and <= weight in every
cell (every colour in [0, 1], to 1e-4 relative); and no output (container states, particles,
ripples, surface, side, summary) holds a NaN or an infinity.

The long form (``--slow``) runs ``LIQUIDLAB_STRESS_TICKS`` ticks (default 432,000: one hour of
simulated time at 120 Hz) per long scenario.

Findings of this suite, each pinned by a test below: F1 (liquid caught on an inner wall above
the level was reported at the wall, so the colour node rejected it), F3 (a colour node whose
first state came after a pour), F4 (absurdly far poses overflowed the geometry), F6 (mixed
colours rounding past 1), F7 (the float32 side buffer overshot its input range by 1e-5 where
1e-6 is asked) and F8 (a transfer point outside its receiver) are fixed.
"""

from __future__ import annotations

import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from stress_lab import (
    Lab,
    Schedule,
    brim_full,
    colour_range,
    dprime_scene,
    emptied,
    faster_faucets,
    problems,
    replace_volume,
    stalls,
)

from liquidlab.nodes.liquid.model import LiquidModel
from liquidlab.nodes.world.rotation import matrix_to_quat, rotation_from_tilt
from liquidlab.nodes.world.scene import load_scene

LAB = Path(__file__).resolve().parents[2] / "launch" / "scenes" / "lab.toml"
TITRATION = LAB.with_name("titration.toml")
BENCH = LAB.with_name("bench.toml")
SHORT_TICKS = 200
LONG_TICKS = int(os.environ.get("LIQUIDLAB_STRESS_TICKS", 432_000))
LONG_CHECK_EVERY = int(os.environ.get("LIQUIDLAB_STRESS_CHECK_EVERY", 120))
DPRIMES = (0.0, 0.05, 1 / 6, 0.5, 1.0, 10.0, 100.0)
OVER_TANK = (0.0, 0.55, 0.02)

CHANGES = {  # stress case -> how it changes the lab scene
    "default": lambda s: s,
    "faucet_10x_over_tank": lambda s: faster_faucets(s, 10.0, OVER_TANK),
    "empty_faucet_10x": lambda s: faster_faucets(emptied(s), 10.0, OVER_TANK),
    "brim_full_tank_faucet_10x": lambda s: faster_faucets(brim_full(s, "tank"), 10.0, OVER_TANK),
    "brim_full_cup": lambda s: brim_full(s, "cup"),
    "no_faucet_empty": lambda s: emptied(faster_faucets(s, 0.0)),
    "titration": lambda s: faster_faucets(load_scene(TITRATION), 10.0, OVER_TANK),  # moles carried too
    "volume": lambda s: replace(s, colour=replace(s.colour, sides="volume")),  # voxel fields, DESIGN 4.3
    # two fixed guests in the bath and two held containers on the schedule (DESIGN 3.6)
    "bench": lambda s: faster_faucets(load_scene(BENCH), 10.0, OVER_TANK),
}
VARIANTS = tuple(CHANGES)


def scene_variant(kind: str):
    """The lab scene changed for one stress case (one of ``VARIANTS``)."""
    return CHANGES[kind](load_scene(LAB))


def stress(lab: Lab, ticks: int, seed: int, check_every: int = 1) -> dict:
    """Run the random schedule with random stalls for ``ticks`` ticks, checking as it goes.

    Returns
    -------
    dict
        ``frames`` (that ran ticks), ``stalls`` (frames of more than one tick), ``coalesced``
        (bursts the colour node saw as one state), ``checks``, ``seconds``, ``recentred`` and
        ``clipped`` (inflow events changed by the F1 and F6 workarounds).
    """
    rng = np.random.default_rng(seed)
    schedule = Schedule(seed, lab.scene.containers[0])
    frames = stalled = coalesced = checks = 0
    due = stalls(rng, lab.scene.world.rate_hz)
    start, next_check = time.perf_counter(), 0
    while lab.liquid.tick < ticks:
        owed = min(next(due), ticks - lab.liquid.tick)
        if owed == 0:  # a frame faster than the tick rate
            continue
        for name in lab.held:
            lab.pose(name, *schedule.pose(lab.liquid.tick))
        coalesce = owed > 1 and rng.random() < 0.5
        lab.run(owed, coalesce=coalesce)
        frames, stalled, coalesced = frames + 1, stalled + (owed > 1), coalesced + coalesce
        if lab.liquid.tick >= next_check:
            next_check = lab.liquid.tick + check_every
            checks += 1
            found = problems(lab)
            assert not found, f"tick {lab.liquid.tick} (seed {seed}): " + "; ".join(found)
    # What the workarounds covered (captures on an inner wall above the level, mixed colours
    # rounding past 1) is fixed: none is on by default, and an event that would need one
    # fails here instead of being patched.
    assert (lab.recentred, lab.clipped) == (0, 0), f"seed {seed}: recentred {lab.recentred}, clipped {lab.clipped}"
    return dict(
        frames=frames,
        stalls=stalled,
        coalesced=coalesced,
        checks=checks,
        seconds=time.perf_counter() - start,
        recentred=lab.recentred,
        clipped=lab.clipped,
    )


@pytest.fixture
def lab_of(graph):
    """Function: a :class:`Lab` of a scene in this test's graph, closed at the end."""
    made = []

    def make(scene, recentre: bool = False, clip: bool = False):
        made.append(Lab(scene, graph, recentre=recentre, clip=clip))
        return made[-1]

    yield make
    for lab in made:
        lab.close()


@pytest.mark.parametrize("dprime", DPRIMES, ids=lambda d: f"D'={d:.3g}")
def test_every_dprime_keeps_the_invariants_through_a_random_run(lab_of, dprime):
    lab = lab_of(dprime_scene(scene_variant("default"), dprime))
    assert lab.colour.dprime(lab.liquid.dt) == pytest.approx(dprime, abs=1e-12)
    out = stress(lab, SHORT_TICKS, seed=int(dprime * 1000) + 7)
    assert out["checks"] == out["frames"] and out["stalls"] > 0


@pytest.mark.parametrize("variant", VARIANTS)
def test_faucets_empty_and_brim_full_containers_keep_the_invariants(lab_of, variant):
    lab = lab_of(dprime_scene(scene_variant(variant), 1.0))
    stress(lab, SHORT_TICKS, seed=11)
    led = lab.liquid.ledger()
    if "10x" in variant:
        assert led.poured == pytest.approx(SHORT_TICKS * 10e-6, rel=1e-9)  # 10 mL a tick


def test_a_brim_full_tank_overflows_and_a_full_cup_turned_upside_down_empties(lab_of):
    lab = lab_of(brim_full(brim_full(faster_faucets(load_scene(LAB), 10.0, OVER_TANK), "tank"), "cup"))
    lab.run(1)  # the colour node's first state
    lab.pose("cup", np.array([0.35, 0.4, 0.0]), np.array([0.0, 1.0, 0.0, 0.0]))
    for _ in range(60):
        lab.run(2, coalesce=True)
        assert not problems(lab)
    states = {c.name: c for c in lab.liquid.containers()}
    assert states["cup"].volume == 0.0
    assert states["tank"].volume == pytest.approx(states["tank"].max_volume, rel=1e-9)
    assert lab.liquid.ledger().removed > 0  # the overflow and the cup's load hit the floor


def test_a_flared_cup_keeps_the_colour_of_what_lands_on_its_wall(lab_of):
    """F1 (fixed): a particle caught on the inner wall joins the liquid at the level."""
    # the shipped lab cup, upright and still, its axis 4 cm from the faucet's stream
    lab = lab_of(load_scene(LAB))
    tap = lab.scene.faucets[0].position
    lab.pose("cup", np.array([tap[0] - 0.04, 0.25, tap[2]]), np.array([1.0, 0.0, 0.0, 0.0]))
    lab.run(120)
    cup = {c.name: c for c in lab.liquid.containers()}["cup"]
    assert cup.volume > 50e-6  # it caught most of the stream
    assert lab.node.counters.get("rejected_inflow", 0) == 0
    assert not problems(lab)


def test_a_colour_node_whose_first_state_comes_after_a_pour_matches_the_liquid(lab_of):
    """F3 (fixed): a colour node starts from the volumes of the first state it sees."""
    lab = lab_of(brim_full(load_scene(LAB), "cup"))
    lab.pose("cup", np.array([0.35, 0.4, 0.0]), np.array([0.0, 1.0, 0.0, 0.0]))  # upside down
    lab.run(5, coalesce=True)  # the colour node's first state is that of tick 5
    assert {c.name: c for c in lab.liquid.containers()}["cup"].volume == 0.0
    assert not problems(lab)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_teleport_from_absurdly_far_away_is_like_one_from_far_away():
    """F4 (fixed): a pose beyond the world's limit is rejected, so it cannot overflow the geometry."""

    def tank_after(far: float) -> float:
        model = LiquidModel(load_scene(LAB))
        for position, ticks in (([far] * 3, 30), ([0.0, 0.1, 0.0], 30)):  # far, then into the tank
            try:
                model.set_pose("cup", position, [1.0, 0.0, 0.0, 0.0])
            except ValueError as exc:
                assert "from the origin" in str(exc)
            for _ in range(ticks):
                model.step()
        return {c.name: c for c in model.containers()}["tank"].volume

    assert tank_after(1e30) == tank_after(1e15)


def test_inflow_colours_stay_within_0_and_1(lab_of):
    """F6 (fixed): mixed colours are clipped, so no inflow colour rounds past 1."""
    lab = lab_of(dprime_scene(scene_variant("faucet_10x_over_tank"), 0.05))
    stress(lab, 160, seed=55)  # the D'=0.05 long run's seed: fails at tick 151
    assert lab.clipped == 0


def test_side_colours_stay_within_the_input_range_to_1e_6(lab_of):
    """F7 (fixed): the side buffer's DCT step ran in float32, whose rounding is relative to
    the largest value; a cell of little weight got colours 1e-5 outside the input range."""
    lab = lab_of(dprime_scene(scene_variant("default"), 1.0))
    stress(lab, 380, seed=3)  # the default long run's seed: 1.00001 at tick 379
    low, high = colour_range(lab.colour.fields("tank")["side"].u)
    assert high <= 1 + 1e-6, (low, high)  # 1 is the greatest input (the tank's blue)
    assert low >= 0.75 - 1e-6, (low, high)  # 0.75 the least (no faucet liquid reaches the tank here)


def test_a_tilted_cup_draining_into_a_brim_full_tank_keeps_the_colour(lab_of):
    lab = lab_of(replace_volume(brim_full(faster_faucets(load_scene(LAB), 0.0), "tank"), "cup", 66.0))
    lab.run(1)
    tilted = matrix_to_quat(rotation_from_tilt(0.67, 1.18, -2.27))  # from the long run's seed 3
    lab.pose("cup", np.array([-0.044, 0.146, 0.016]), tilted)
    lab.run(1)
    assert {c.name: c for c in lab.liquid.containers()}["cup"].dipped_in == "tank"
    assert not problems(lab)


@pytest.mark.slow
@pytest.mark.timeout(0)
@pytest.mark.parametrize("variant", ("default", "brim_full_tank_faucet_10x"))
def test_hours_of_simulated_time_keep_the_invariants(lab_of, variant):
    lab = lab_of(dprime_scene(scene_variant(variant), 1.0))
    out = stress(lab, LONG_TICKS, seed=3, check_every=LONG_CHECK_EVERY)
    print(
        f"\n{variant}: {LONG_TICKS} ticks ({LONG_TICKS / 120 / 3600:.2f} h simulated) in {out['seconds']:.0f} s, {out}"
    )


@pytest.mark.slow
@pytest.mark.timeout(0)
@pytest.mark.parametrize("dprime", DPRIMES, ids=lambda d: f"D'={d:.3g}")
def test_every_dprime_over_a_long_run(lab_of, dprime):
    lab = lab_of(dprime_scene(scene_variant("faucet_10x_over_tank"), dprime))
    stress(lab, max(LONG_TICKS // 20, SHORT_TICKS), seed=int(dprime * 1000) + 5, check_every=10)


def uniform_ph(volume_l: float, acid: float, initial_l: float = 5.0) -> float:
    """pH of the titration tank's liquid, well mixed, when it holds ``volume_l`` litres: its
    ``acid`` M HCl and what came through the cup, all the faucet's 0.1 M NaOH, both with 4e-5 M
    bromothymol blue (added as its yellow monoanion, pKa 7.10 to the blue dianion). The charge
    balance solved by scipy's brentq, not by the lab's Newton."""
    from scipy.optimize import brentq

    cl, na = acid * initial_l / volume_l, 0.1 * (volume_l - initial_l) / volume_l
    btb, kw, ka = 4e-5, 10**-13.995, 10**-7.1

    def balance(ph: float) -> float:
        h = 10.0**-ph
        return h + na - kw / h - cl - btb * (1 + ka / (ka + h))

    return brentq(balance, 0.0, 14.0, xtol=1e-12)


def test_a_titration_poured_through_the_cup_gives_the_ph_of_all_it_added(lab_of):
    """DESIGN 9.3: fill the cup with base under the faucet, pour it into the acid; the tank's pH
    is that of the total added, and every mole is accounted for (what spilled, in flight);
    its grid, once diffused to mixed, has that pH in every cell."""
    scene = load_scene(TITRATION)
    lab = lab_of(scene)
    under, over = np.array([0.16, 0.25, 0.0]), np.array([0.05, 0.32, 0.0])
    lab.pose("cup", under, np.array([1.0, 0, 0, 0]))
    lab.run(360)  # three seconds of base
    for k in range(1, 91):  # over the tank, tipped to 120 degrees
        lab.pose("cup", over, matrix_to_quat(rotation_from_tilt(0.0, np.radians(120.0 * k / 90), 0.0)))
        lab.run(2)
    lab.run(240)
    tank = {c.name: c for c in lab.liquid.containers()}["tank"]
    assert tank.volume > 5.05e-3, "nothing was poured"
    got = lab.node.stepper.contents.ph("tank", tank.volume)
    acid = dict(next(s for s in scene.solutions if s.name == "acid").species)["HCl"]
    assert got == pytest.approx(uniform_ph(tank.volume * 1e3, acid), abs=0.02)
    assert not problems(lab)
    for _ in range(40):  # minutes of diffusion on the tank's grids: mixed
        lab.node.model.step(30.0)
    cells = lab.node.model.ph("tank")
    assert np.nanmax(np.abs(cells - uniform_ph(tank.volume * 1e3, acid))) < 0.02, "the grid mixed is the books' pH"
