"""Who computes: the node runtime and one folder per node.

`NODES` maps each node kind (DESIGN.md 2.1) to the class that implements it, as
"module:Class" so that `liquidlab run KIND` imports only the node it starts.
"""

NODES: dict[str, str] = {
    "liquid": "liquidlab.nodes.liquid.node:LiquidNode",
    "colour": "liquidlab.nodes.colour.node:ColourNode",
    "render": "liquidlab.nodes.render.node:RenderNode",
    "talker": "liquidlab.nodes.demo.node:Talker",
    "listener": "liquidlab.nodes.demo.node:Listener",
}
