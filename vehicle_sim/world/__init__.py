"""The physics core: kinematics (eqs 5-7), fire spread (eqs 1-2 and the wind-driven ellipse),
sensing (eq 8, temperature), quench (eqs 9-13), tanks, batteries and failsafes; ``step`` is the one
step, ``core.World`` its stateful wrapper.  This ``__init__`` imports nothing, so a leaf module
(``fire``, ``ellipse`` ...) can be imported without loading the world.
"""
