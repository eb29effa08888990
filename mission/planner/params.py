"""Planner parameters, read and validated from a scenario's planner tables."""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Callable, NamedTuple

from vehicle_sim.scenario.models import PhysicsParams
from vehicle_sim.scenario import Scenario, ScenarioError

if TYPE_CHECKING:             # the annotation only: resources imports this module
    from mission.planner.resources import ResourcePolicyParams

__all__ = ["PlannerParams", "TickParams", "tick_params", "BROWNIAN_LEGS", "MEMBER_WAYPOINTS",
           "DFC_RULES", "OMS_VARIANTS", "REPULSION"]

# The named readings of the paper's text, each a tuple of choices (what each means, the default
# and why: docs/parameters.md): [search] brownian_leg (eq 17's l as |N(0, 1)| or signed, MSCIDC's
# and OMS's Brownian legs alike), [swarm] member_waypoints (each member on reaching its own, the
# swarm when any member arrives, or the swarm's leg as k*'s waypoint with the members free around
# it), [baselines] dfc_rules (DFC as a spacing law only, or OMS's two rules: planner/dfc.py) and
# oms_variant (OMS's levels on the temperature detector or the imager), [merging] repulsion
# (Algorithm 1's, or "off": the ablation of docs/claims.md).  A key read with ``_choice`` may be
# absent: it then means the first entry.
BROWNIAN_LEGS = ("abs", "signed")
MEMBER_WAYPOINTS = ("per_member", "swarm", "leader")
DFC_RULES = ("none", "oms")
OMS_VARIANTS = ("chemotaxis", "imager")
REPULSION = ("on", "off")


def _choice(section, key: str, choices: tuple[str, ...]) -> str:
    """A named reading; absent means the first reading (the first entry of ``choices``)."""
    value = section.str(key, choices[0])
    if value not in choices:
        raise ScenarioError(f"{section.source}: [{section.name}] {key}: expected one of "
                            f"{', '.join(repr(c) for c in choices)}, got {value!r}")
    return value


@dataclass(frozen=True)
class PlannerParams:
    width_m: float
    height_m: float
    n_fires: int              # the number of fires is assumed known (Sec. III-C, F_r of eq 22)
    # sensing thresholds
    gamma: float
    gamma0: float
    xi_k: float
    sigma_m: float            # sigma of eq 8 (the imager), for planners that size a sweep by it
    # search, eqs 14-17
    k_phi: float
    k_e: float
    levy_mu: float
    levy_max_leg: float
    levy_step_m: float
    brownian_step_m: float
    waypoint_tolerance_m: float
    brownian_leg: str         # BROWNIAN_LEGS
    # swarm
    swarm_radius_m: float
    member_waypoints: str     # MEMBER_WAYPOINTS
    # mitigation
    k_m: float
    delta_theta: float
    quench_speed_mps: float
    spray_range_m: float
    # merging
    delta_a_m2: float
    delta_f: int
    delta_s: int
    repulsion: str            # REPULSION
    # baselines
    dfc_gain: float
    oms_cone_rad: float
    dfc_rules: str            # DFC_RULES
    dfc_footprint_m2: float   # A_fp: ground area one DFC sprayer quenches at a time
    oms_variant: str          # OMS_VARIANTS
    dt: float
    # the resource policy (mission/planner/resources.py): None without [resource_policy]
    resources: "ResourcePolicyParams | None" = None

    @classmethod
    def from_scenario(cls, scn: Scenario, physics: PhysicsParams | None = None) -> "PlannerParams":
        physics = physics or PhysicsParams.from_scenario(scn)
        se, sw, mi, me, ba = (scn.section(name) for name in
                              ("search", "swarm", "mitigation", "merging", "baselines"))
        return cls(
            width_m=scn.width_m,
            height_m=scn.height_m,
            n_fires=scn.n_fires,
            gamma=physics.gamma,
            gamma0=me.float("gamma0", lo=0.0, hi=physics.gamma, lo_open=True, hi_open=True),
            sigma_m=physics.sigma_m,
            xi_k=se.float("xi_k", lo=0.0, lo_open=True),
            k_phi=se.float("k_phi_rad", lo=0.0, hi=2 * math.pi + 1e-12, lo_open=True),
            k_e=se.float("k_e_per_k", hi=0.0, hi_open=True),
            levy_mu=se.float("levy_mu", lo=1.0, hi=3.0, lo_open=True),
            levy_max_leg=se.float("levy_max_leg", lo=1.0, lo_open=True),
            levy_step_m=se.float("levy_step_m", lo=0.0, lo_open=True),
            brownian_step_m=se.float("brownian_step_m", lo=0.0, lo_open=True),
            waypoint_tolerance_m=se.float("waypoint_tolerance_m", lo=0.0, lo_open=True),
            brownian_leg=se.choice("brownian_leg", BROWNIAN_LEGS),
            swarm_radius_m=sw.float("radius_m", lo=0.0, lo_open=True),
            member_waypoints=sw.choice("member_waypoints", MEMBER_WAYPOINTS),
            k_m=mi.float("k_m", hi=0.0, hi_open=True),
            delta_theta=mi.float("delta_theta_rad", lo=0.0, hi=math.pi),
            quench_speed_mps=physics.quench_speed_mps,
            spray_range_m=physics.spray_range_m,
            delta_a_m2=me.float("delta_a_m2", lo=0.0),
            delta_f=me.int("delta_f", lo=0),
            delta_s=me.int("delta_s", lo=1),
            repulsion=_choice(me, "repulsion", REPULSION),
            dfc_gain=ba.float("dfc_gain", lo=0.0, lo_open=True),
            oms_cone_rad=ba.float("oms_cone_rad", lo=0.0, hi=math.pi, lo_open=True),
            dfc_rules=(rules := _choice(ba, "dfc_rules", DFC_RULES)),
            dfc_footprint_m2=(ba.float("dfc_footprint_m2", lo=0.0, lo_open=True)
                              if rules != "none" else math.inf),
            oms_variant=_choice(ba, "oms_variant", OMS_VARIANTS),
            dt=physics.planner_dt_s,
            resources=_resource_policy(scn, physics),
        )


def _resource_policy(scn: Scenario, physics: PhysicsParams):
    """The scenario's resource policy parameters (None without ``[resource_policy]``)."""
    if "resource_policy" not in scn.data:
        return None
    from mission.planner.resources import policy_params_from_scenario
    return policy_params_from_scenario(scn, physics)


# [swarm] member_waypoints as TickParams.member_waypoints (search.SWARM, PER_MEMBER, LEADER)
MEMBER_WAYPOINT_CODES = {"swarm": 0, "per_member": 1, "leader": 2}

# How PlannerParams reaches the compiled ticks (``TickParams``, derived below from the one list of
# fields, the dataclass's): every number as it is, under its own name; each named reading as a
# flag or code, (its name in the tick, its type, the conversion); the fields no tick reads left out.
# A new number is written once, in PlannerParams.
_TICK_READINGS = {
    "brownian_leg": ("brownian_abs", bool, lambda v: v == "abs"),
    "member_waypoints": ("member_waypoints", int, MEMBER_WAYPOINT_CODES.__getitem__),
    "repulsion": ("repulsion", bool, lambda v: v == "on"),
    "dfc_rules": ("dfc_rules", bool, lambda v: v == "oms"),
    "oms_variant": ("oms_imager", bool, lambda v: v == "imager"),
}
_NOT_IN_TICK = ("n_fires", "sigma_m", "resources")
_NUMBERS = {"float": float, "int": int}


def _tick_fields() -> list[tuple[str, str, type, Callable]]:
    """(PlannerParams field, TickParams field, type, conversion), in PlannerParams's order."""
    out = []
    for f in fields(PlannerParams):
        if f.name in _NOT_IN_TICK:
            continue
        if f.name in _TICK_READINGS:
            out.append((f.name, *_TICK_READINGS[f.name]))
        else:
            typ = _NUMBERS[f.type]                 # a number (annotations are strings here)
            out.append((f.name, f.name, typ, typ))
    return out


_TICK_FIELDS = _tick_fields()
# PlannerParams as the compiled ticks read them: the numbers under the same names, the named
# readings as flags and codes (numba takes a NamedTuple of scalars as one typed record, which
# costs no reference count to pass)
TickParams = NamedTuple("TickParams", [(name, typ) for _, name, typ, _ in _TICK_FIELDS])


def tick_params(prm: PlannerParams) -> TickParams:
    return TickParams(*(conv(getattr(prm, src)) for src, _, _, conv in _TICK_FIELDS))
