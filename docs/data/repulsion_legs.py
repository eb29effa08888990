"""How close a repelled swarm comes to the fire it was repelled from, leg by leg (issue 22).

The MSCIDC planner flown tick by tick on the numba world (the experiment's missions bit for
bit), the experiment's seeds mission_seed(1, r), r = 0 .. N-1 (default 20), paper.toml or the
scenario given.  For every repulsion leg: the fire it was repelled from (the mitigated fire the
swarm sensed most strongly when the repulsion began), the leader's (k*'s) and the swarm centre's
distance to that fire's centre at the start, their closest approach over the leg, and the angle
between the leader's velocity and its bearing to the fire at the start (0 = flying at it).

    python docs/data/repulsion_legs.py [N] [scenario.toml]
"""
import sys

import numpy as np

from mission.lab.experiment import mission_seed
from mission.link.runner import MissionSetup
from vehicle_sim.scenario import load_scenario
from vehicle_sim.seam import wire_commands, wire_observation
from vehicle_sim.world.core import World


def _legs(scn, seed):
    setup = MissionSetup.build(scn, "MSCIDC", None, seed)
    pl, p0, rng = setup.start()
    S, V, F = pl.S, pl.V, pl.F
    world = World(scn, setup.physics, p0.shape[0])
    obs = wire_observation(world.reset(p0, rng))
    open_legs, done = {}, []
    while not world.all_out and obs.t < setup.physics.time_cap_s - 1e-9:
        before = S.repel_n.copy()
        cmd = pl.step(obs)
        for i in range(S.bounds.size - 1):
            members = np.arange(S.bounds[i], S.bounds[i + 1])
            live = members[V.alive[members]]
            if not live.size:
                continue
            centre = obs.p[live].mean(axis=0)
            if S.repel_n[i, 0] > before[i, 0]:                    # a repulsion begins
                if i in open_legs:
                    done.append(open_legs.pop(i))
                P = obs.P[live].max(axis=0)
                fires = [j for j in range(F.a.size) if F.nfs[j] and not F.out[j]]
                j = max(fires, key=lambda jj: P[jj])
                c, lead = world.fires.centres[j], S.leader[i]
                to_fire = c - obs.p[lead]
                speed = np.hypot(*obs.v[lead])
                cos = obs.v[lead] @ to_fire / (speed * np.hypot(*to_fire)) if speed > 0 else 0.0
                d_l, d_c = np.hypot(*to_fire), np.hypot(*(centre - c))
                open_legs[i] = dict(fire=j, lead=lead, angle=np.degrees(np.arccos(np.clip(cos, -1, 1))),
                                    d_l=d_l, d_c=d_c, min_l=d_l, min_c=d_c, t0=obs.t)
            leg = open_legs.get(i)
            if leg is None:
                continue
            if np.isnan(S.repel_phi[i]):                          # the leg is over
                leg["reached"] = S.repel_n[i, 1] > before[i, 1]
                done.append(open_legs.pop(i))
                continue
            c = world.fires.centres[leg["fire"]]
            leg["min_l"] = min(leg["min_l"], np.hypot(*(obs.p[leg["lead"]] - c)))
            leg["min_c"] = min(leg["min_c"], np.hypot(*(centre - c)))
        obs = wire_observation(world.step(wire_commands(cmd)))
    return done


def main(n: int, scenario: str | None) -> None:
    scn = load_scenario(scenario)
    legs = [leg for r in range(n) for leg in _legs(scn, mission_seed(1, r))]
    fall_l = np.array([leg["d_l"] - leg["min_l"] for leg in legs])
    fall_c = np.array([leg["d_c"] - leg["min_c"] for leg in legs])
    print(f"{len(legs)} repulsion legs in {n} missions")
    for name, f in (("leader", fall_l), ("swarm centre", fall_c)):
        q50, q90, q99 = np.percentile(f, [50, 90, 99])
        print(f"{name}: closest approach below the start distance, m: median {q50:.1f}, "
              f"90 % {q90:.1f}, 99 % {q99:.1f}, max {f.max():.1f}")
    print("worst legs (leader's fall m, centre's fall m, leader's angle to the fire deg, t0 s):")
    for k in np.argsort(-fall_l)[:5]:
        leg = legs[k]
        print(f"  {fall_l[k]:6.1f} {fall_c[k]:6.1f} {leg['angle']:6.1f} {leg['t0']:7.0f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20, sys.argv[2] if len(sys.argv) > 2 else None)
