"""The topics of DESIGN.md 2.3: name, message type, whether latched, and the default delivery."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Generic, TypeVar

from .base import Message
from .chem import ChemSummary
from .colour import ColourSummary, SideColour, SurfaceColour, VolumeColour
from .input import Picked, Pose, TrackerSample
from .liquid import ContainerStates, HeightField, Inflow, Ledger, Particles
from .render import Pointer, RenderFrame, RenderStats, View
from .scene import Scene
from .std import Clock, ClockDone, Command, ParamSet

M = TypeVar("M", bound=Message)


@dataclass(frozen=True)
class Topic(Generic[M]):
    """A topic name bound to its message type.

    ``policy`` is the default delivery for subscribers (`latest`, `all`, or `queue N`);
    ``latched`` topics are kept by the hub and handed to late subscribers; ``heavy`` topics are
    only published while someone subscribes. ``history`` messages of a topic are kept by the
    hub, not only the last, and handed to late subscribers as well (ROS 2's transient-local
    durability with a depth): a respawned node gets what was sent while it was down.
    """

    name: str
    type: type[M]
    latched: bool = False
    policy: str = "latest"
    heavy: bool = False
    history: int = 0

    def of(self, suffix: str) -> Topic[M]:
        """A member of a topic family: ``RIPPLES.of("tank")`` is `/liquid/ripples/tank`."""
        if not self.name.endswith("/"):
            raise ValueError(f"{self.name} is not a topic family")
        return Topic(self.name + suffix, self.type, self.latched, self.policy, self.heavy, self.history)

    @property
    def kept(self) -> int:
        """How many of its last messages the hub keeps for late subscribers (0: none)."""
        return max(self.history, 1 if self.latched else 0)


SCENE = Topic("/scene", Scene, latched=True, policy="all")
POSE = Topic("/input/pose", Pose)
PICKED = Topic("/input/picked", Picked, latched=True)
TRACKER_SAMPLES = Topic("/tracker/samples", TrackerSample, policy="queue 64")
TRACKER_ZERO = Topic("/tracker/zero", Command, policy="all")
CONTAINERS = Topic("/liquid/containers", ContainerStates, policy="all")
LEDGER = Topic("/liquid/ledger", Ledger)
PARTICLES = Topic("/liquid/particles", Particles, heavy=True)
# 8.5 s at 120 Hz: a colour node respawned (in about 2 s) gets every tick's inflow since its snapshot
INFLOW = Topic("/liquid/inflow", Inflow, policy="all", history=1024)
RIPPLES = Topic("/liquid/ripples/", HeightField, heavy=True)
SURFACE = Topic("/colour/surface/", SurfaceColour, heavy=True)
SIDE = Topic("/colour/side/", SideColour, heavy=True)
VOLUME = Topic("/colour/volume/", VolumeColour, heavy=True)
SUMMARY = Topic("/colour/summary", ColourSummary)
CHEM_SUMMARY = Topic("/chem/summary", ChemSummary)
VIEW = Topic("/render/view", View, latched=True)
POINTER = Topic("/render/pointer", Pointer)
STATS = Topic("/render/stats", RenderStats)
FRAME = Topic("/render/frame", RenderFrame)
CLOCK = Topic("/clock", Clock, policy="all")
CLOCK_DONE = Topic("/clock/done", ClockDone, policy="all")
PLAY_CONTROL = Topic("/play/control", Command, policy="all")
PARAM_SET = Topic("/param/set", ParamSet, policy="all")

ALL: tuple[Topic, ...] = (
    SCENE,
    POSE,
    PICKED,
    TRACKER_SAMPLES,
    TRACKER_ZERO,
    CONTAINERS,
    LEDGER,
    PARTICLES,
    INFLOW,
    RIPPLES,
    SURFACE,
    SIDE,
    VOLUME,
    SUMMARY,
    CHEM_SUMMARY,
    VIEW,
    POINTER,
    STATS,
    FRAME,
    CLOCK,
    CLOCK_DONE,
    PLAY_CONTROL,
    PARAM_SET,
)


def known(name: str) -> Topic | None:
    """The declared topic (or family member) of that name, if any."""
    for topic in ALL:
        if name == topic.name or (
            topic.name.endswith("/") and name.startswith(topic.name) and len(name) > len(topic.name)
        ):
            return topic if name == topic.name else topic.of(name[len(topic.name) :])
    return None
