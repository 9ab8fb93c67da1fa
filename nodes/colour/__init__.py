"""liquidlab: nodes/colour.

The colour model (pure numpy/scipy): ``model.py`` (ColourModel, what the node wraps),
``stepper.py`` (the model stepped on the liquid's ticks: inflow, outflow, diffusion),
``scenes.py`` (which /scene the node follows), ``placement.py`` (containers placed per tick),
``surface.py`` (a container's surface grid), ``side.py`` (the DCS side buffer),
``field.py`` (weight and pigment on one grid), ``diffusion.py`` (the steppers),
``checks.py`` (input errors) and ``reference.py`` (exact references for tests and benches).
"""
