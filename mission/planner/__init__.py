"""Planners: pure functions of observations, their own state and a seeded generator.

One module per concept of the paper's Section III: ``swarm`` (eqs 3-4, local attraction),
``walks`` (Levy/Brownian/Uniform/Normal leg lengths), ``search`` (eqs 14-17), ``sectors`` (eq 18),
``mitigation`` (eqs 19-21), ``merging`` (eq 22, repulsion), ``dfc`` (dynamic formation control of
the baselines), ``resources`` (the resource policy); ``mscidc`` (Algorithm 1) and ``baselines``
put them together as one compiled tick each, on the records of ``common`` and ``params``
(numba; plain Python under ``NUMBA_DISABLE_JIT=1``).  ``protocol`` says
what any planner is, ``registry`` finds one by name (entry points ``swarmfire.planners`` or
``module:Class``), ``builtin`` registers the paper's five (docs/planners.md).
"""
