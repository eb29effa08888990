"""Net displacement of searching swarm centres (docs/results.md, "Second reading", item 6).

Flies MSCIDC (7 swarms, seeds 1-3, first 20 simulated minutes) on the first reading with and
without per-member waypoints, with the swarm flying k*'s leg ("leader"), and with K_phi = pi, and prints the mean net displacement of a
searching swarm's centre per 5 minutes and the share of member-ticks outside r_s.

    .venv/bin/python docs/data/swarm_centre_speed.py
"""
import numpy as np
from mission.link.runner import MissionSetup
from mission.lab.ablation import first_reading_path
from vehicle_sim.scenario import load_scenario
from vehicle_sim.seam import wire_commands, wire_observation
from vehicle_sim.world.core import World
base = load_scenario(first_reading_path())
for name, ov in [("swarm", {}), ("per_member", {"swarm": {"member_waypoints": "per_member"}}),
                 ("per_member K=pi", {"swarm": {"member_waypoints": "per_member"}, "search": {"k_phi_rad": np.pi}}),
                 ("swarm K=pi", {"search": {"k_phi_rad": np.pi}}),
                 ("leader", {"swarm": {"member_waypoints": "leader"}}),
                 ("leader K=pi", {"swarm": {"member_waypoints": "leader"}, "search": {"k_phi_rad": np.pi}})]:
    scn = base.with_overrides(ov)
    net, outside, n = [], 0, 0
    for seed in (1, 2, 3):
        setup = MissionSetup.build(scn, "MSCIDC", [3,2,2,2,2,2,2], seed)
        planner, p0, rng = setup.start()
        w = World(scn, setup.physics, p0.shape[0]); obs = wire_observation(w.reset(p0, rng))
        hist = []
        for t in range(1200):   # first 20 min: searching mostly
            obs = wire_observation(w.step(wire_commands(planner.step(obs))))
            c = np.array([obs.p[planner.S.bounds[i]:planner.S.bounds[i+1]].mean(0) for i in range(7)])
            srch = planner.S.fire < 0
            hist.append((c, srch))
            for i in range(7):
                if srch[i]:
                    m = obs.p[planner.S.bounds[i]:planner.S.bounds[i+1]]
                    outside += int((np.hypot(*(m - c[i]).T) >= 400).sum()); n += len(m)
        for k in range(0, 1200 - 300, 300):
            c0, s0 = hist[k]; c1, s1 = hist[k + 300]
            for i in range(7):
                if s0[i] and s1[i]:
                    net.append(np.hypot(*(c1[i] - c0[i])))
    print(f"{name:18s} net centre displacement per 5 min: {np.mean(net):7.1f} m; member-ticks outside r_s: {outside / n:.3f}")
