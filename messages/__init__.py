"""What flows: typed message definitions, the msgpack codec and the type registry.

Importing this package registers every message type (`liquidlab msg list`).
"""

from . import chem, colour, input, liquid, render, scene, std  # noqa: F401  (registers the types)
from .base import REGISTRY, DecodeError, Header, Message, Struct, lookup
from .chem import ChemSummary, ContainerChemistry
from .codec import Envelope, decode, encode, parse_envelope
from .colour import ColourSummary, ContainerColour, SideColour, SurfaceColour, VolumeColour
from .input import Picked, Pose, TrackerSample
from .liquid import ContainerState, ContainerStates, HeightField, Inflow, InflowEvent, Ledger, Particles
from .render import Pointer, RenderFrame, RenderStats, View
from .scene import Scene
from .std import Clock, ClockDone, Command, ParamSet
from .topics import Topic

__all__ = [
    "REGISTRY",
    "ChemSummary",
    "Clock",
    "ClockDone",
    "ColourSummary",
    "Command",
    "ContainerChemistry",
    "ContainerColour",
    "ContainerState",
    "ContainerStates",
    "DecodeError",
    "Envelope",
    "Header",
    "HeightField",
    "Inflow",
    "InflowEvent",
    "Ledger",
    "Message",
    "ParamSet",
    "Particles",
    "Pointer",
    "Picked",
    "Pose",
    "RenderFrame",
    "RenderStats",
    "Scene",
    "SideColour",
    "Struct",
    "SurfaceColour",
    "Topic",
    "TrackerSample",
    "View",
    "VolumeColour",
    "decode",
    "encode",
    "lookup",
    "parse_envelope",
]
