"""Global regulative merging (eq 22) and repulsion."""
from __future__ import annotations

__all__ = ["merge_condition", "repelled"]


def merge_condition(area_m2: float, fires_remaining: int, n_swarms_on_fire: int,
                    delta_a: float, delta_f: int, delta_s: int) -> bool:
    """Eq 22: (A_f > delta_A or F_r < delta_f) and N_qs < delta_s."""
    return (area_m2 > delta_a or fires_remaining < delta_f) and n_swarms_on_fire < delta_s


def repelled(P: float, gamma0: float, gamma: float) -> bool:
    """The band of Algorithm 1 in which a swarm is repelled by a fire another swarm mitigates:
    gamma0 < P < gamma.  (A swarm that comes within detection range, P >= gamma, of such a fire
    without the merge condition is repelled as well, so it never joins uninvited.)"""
    return gamma0 < P
