"""What one agent (one UAV) observes and commands, as Gymnasium spaces, and the conversions
between the seam's arrays (``vehicle_sim.seam``) and the per-agent dictionaries.

The keys, shapes, units and bounds are docs/env.md's ("Observation", "Action").  Every float is
as the seam carries it (float32 values held in float64), so a planner fed them computes exactly
what it computes in-process.  The optional keys (``features_of``: resources, the wind-driven
fire) come only with their scenario, so the paper's space is unchanged; ``share="swarm"`` adds
the rows of the agent's launch swarm (``swarm_*``) and the fires any member sees.
``mode="velocity"`` actions are flown as setpoints (``commands``).
"""
from __future__ import annotations

import numpy as np
from gymnasium import spaces

from vehicle_sim.seam import Commands, Observation

__all__ = ["MODES", "SHARES", "observation_space", "action_space", "fleet_arrays", "observations",
           "features_of", "commands", "flat_space", "flat", "flat_actions", "FLAT_WIDTH",
           "ACTION_KEYS"]

MODES = ("position", "velocity")
# an action's keys per mode: 2-vectors, then the sprayer; a flat action's numbers per UAV
ACTION_KEYS = {"position": ("p_ref", "v_ff", "spray"), "velocity": ("v", "spray")}
FLAT_WIDTH = {m: 2 * (len(k) - 1) + 1 for m, k in ACTION_KEYS.items()}
SHARES = ("none", "swarm")
INF = np.inf


def _box(shape, lo=-INF, hi=INF):
    return spaces.Box(lo, hi, shape=shape, dtype=np.float64)


def observation_space(n_f: int, share: str, swarm_max: int,
                      features: tuple[str, ...] = ()) -> spaces.Dict:
    """``features``: the optional keys the scenario has (``features_of``)."""
    d = {"t": _box((1,), 0.0), "p": _box((2,)), "v": _box((2,)), "T": _box((1,)),
         "dTdt": _box((1,)), "P": _box((n_f,), 0.0, 1.0), "fire_seen": spaces.MultiBinary(n_f),
         "fire_centre": _box((n_f, 2)), "fire_a": _box((n_f,), 0.0), "fire_b": _box((n_f,), 0.0),
         "alive": spaces.MultiBinary(1)}
    optional = {"water_kg": _box((1,), 0.0), "battery_frac": _box((1,), 0.0, 1.0),
                "docked": _box((1,), 0.0, 4.0), "fire_theta": _box((n_f,), 0.0, 2.0 * np.pi)}
    d.update({k: optional[k] for k in features})
    if share == "swarm":
        m = swarm_max
        d.update({"swarm_member": spaces.MultiBinary(m), "swarm_p": _box((m, 2)),
                  "swarm_v": _box((m, 2)), "swarm_T": _box((m,)), "swarm_dTdt": _box((m,)),
                  "swarm_alive": spaces.MultiBinary(m), "swarm_fire_seen": spaces.MultiBinary(n_f),
                  "swarm_fire_centre": _box((n_f, 2)), "swarm_fire_a": _box((n_f,), 0.0),
                  "swarm_fire_b": _box((n_f,), 0.0)})
    return spaces.Dict(d)


def flat_space(one: spaces.Dict, n: int) -> spaces.Box:
    """n agents' observations of space ``one`` as one float64 Box (``flat``'s layout)."""
    per = spaces.flatten_space(one)
    return spaces.Box(np.tile(per.low, n), np.tile(per.high, n), dtype=np.float64)


def flat(fleet: dict[str, np.ndarray], keys: tuple[str, ...]) -> np.ndarray:
    """The fleet's observations (``fleet_arrays``) as one vector: agents in number order, each
    agent's keys in ``keys`` order (the Dict space's sorted order), each raveled C-order; equal to
    ``gymnasium.spaces.flatten`` of each agent's Dict, concatenated (tests/test_env.py).  A
    batched fleet (key -> (B, n, ...)) gives (B, n * per-agent size), row b the vector of b."""
    rows = fleet["p"].shape[:-1]                    # (n,) or (B, n)
    per = np.concatenate([fleet[k].reshape(*rows, -1) for k in keys], axis=-1, dtype=np.float64)
    return per.reshape(*rows[:-1], -1)


def flat_actions(a: np.ndarray, mode: str) -> dict[str, np.ndarray]:
    """Flat actions (..., n, FLAT_WIDTH[mode]), per UAV ``[p_ref_x, p_ref_y, v_ff_x, v_ff_y,
    spray]`` or ``[v_x, v_y, spray]``, as the action arrays (..., n, ...); spray on above 0.5."""
    spray = a[..., -1] > 0.5
    if mode == "velocity":
        return {"v": a[..., 0:2], "spray": spray}
    return {"p_ref": a[..., 0:2], "v_ff": a[..., 2:4], "spray": spray}


def action_space(mode: str, width_m: float, height_m: float, v_max: float) -> spaces.Dict:
    """The bounds are the range a policy should use (the area, the airframe speed limit); the env
    passes any finite value on unclipped, as the seam does: MSCIDC's mitigation feed-forward
    exceeds V_max (eq 21) and the vehicle clips |v_r| itself (vehicle_sim.world.kinematics)."""
    vel = spaces.Box(-v_max, v_max, shape=(2,), dtype=np.float64)
    if mode == "velocity":
        return spaces.Dict({"v": vel, "spray": spaces.Discrete(2)})
    area = spaces.Box(np.zeros(2), np.array([width_m, height_m]), dtype=np.float64)
    return spaces.Dict({"p_ref": area, "v_ff": vel, "spray": spaces.Discrete(2)})


def _seen_profiles(seen: np.ndarray, obs: Observation):
    """(centre, a, b) per row of ``seen`` (rows x n_f bool), 0 where not seen."""
    # a fire some row sees has its profile in obs (NaN only where no vehicle sees it); any
    # leading batch axes of obs (mission.env.batch) broadcast over the rows
    centre = np.where(seen[..., None], obs.fire_centre[..., None, :, :], 0.0)
    a = np.where(seen, obs.fire_a[..., None, :], 0.0)
    b = np.where(seen, obs.fire_b[..., None, :], 0.0)
    return centre, a, b


def fleet_arrays(obs: Observation, gamma: float, share: str, swarm_rows: np.ndarray,
                 features: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """Every agent's observation at once: key -> array of shape (n, *the key's shape).
    ``swarm_rows`` (n, m) holds, for each vehicle, its swarm's members (-1 padding).

    The batched env passes B observations stacked (``t`` of shape (B,), every array with a
    leading axis B): the result is then key -> (B, n, ...), row b what ``obs`` b alone gives."""
    seen = obs.P > gamma
    centre, a, b = _seen_profiles(seen, obs)
    rows = obs.p.shape[:-1]                         # (n,) or (B, n)
    t = np.broadcast_to(np.asarray(obs.t, dtype=float)[..., None, None], (*rows, 1)).copy()
    out = {"t": t, "p": obs.p, "v": obs.v, "T": obs.T[..., None],
           "dTdt": obs.dTdt[..., None], "P": obs.P, "fire_seen": seen.astype(np.int8),
           "fire_centre": centre, "fire_a": a, "fire_b": b,
           "alive": obs.alive.astype(np.int8)[..., None]}
    out.update(_optional_arrays(obs, seen, features))
    if share == "swarm":
        out.update(_swarm_arrays(obs, seen, swarm_rows))
    return out


def features_of(scenario, moving: bool) -> tuple[str, ...]:
    """The optional observation keys of ``scenario``: its resources and the wind-driven fire."""
    water, battery = scenario.water is not None, scenario.battery is not None
    has = {"water_kg": water, "battery_frac": battery, "docked": water or battery,
           "fire_theta": moving}
    return tuple(key for key, on in has.items() if on)


def _optional_arrays(obs: Observation, seen: np.ndarray, features: tuple[str, ...]) -> dict:
    out = {key: getattr(obs, key)[..., None] for key in ("water_kg", "battery_frac")
           if key in features}
    if "docked" in features:
        out["docked"] = obs.docked.astype(np.float64)[..., None]
    if "fire_theta" in features:
        out["fire_theta"] = np.where(seen, np.nan_to_num(obs.fire_theta)[..., None, :], 0.0)
    return out


def observations(fleet: dict[str, np.ndarray], agents: list[str]) -> dict[str, dict]:
    """The per-agent observations (row k of every fleet array, as views)."""
    items = list(fleet.items())
    return {name: {key: arr[k] for key, arr in items} for k, name in enumerate(agents)}


def _swarm_arrays(obs: Observation, seen: np.ndarray, rows: np.ndarray) -> dict[str, np.ndarray]:
    member = rows >= 0
    idx = np.where(member, rows, 0)
    lead = obs.p.shape[:-2]                         # () or (B,)

    def of(x, k):                                   # x's rows of every swarm: (..., n, m, ...)
        return np.take(x, idx, axis=x.ndim - k)

    swarm_seen = (of(seen, 2) & member[..., None]).any(axis=-2)
    centre, a, b = _seen_profiles(swarm_seen, obs)
    return {"swarm_member": np.broadcast_to(member.astype(np.int8), (*lead, *member.shape)).copy(),
            "swarm_p": np.where(member[..., None], of(obs.p, 2), 0.0),
            "swarm_v": np.where(member[..., None], of(obs.v, 2), 0.0),
            "swarm_T": np.where(member, of(obs.T, 1), 0.0),
            "swarm_dTdt": np.where(member, of(obs.dTdt, 1), 0.0),
            "swarm_alive": (member & of(obs.alive, 1)).astype(np.int8),
            "swarm_fire_seen": swarm_seen.astype(np.int8), "swarm_fire_centre": centre,
            "swarm_fire_a": a, "swarm_fire_b": b}


def commands(actions: dict, agents: list[str], obs: Observation, mode: str,
             planner_dt_s: float) -> Commands:
    """The seam's Commands from one action per agent (a missing agent, a wrong shape or a
    non-finite value is refused, naming the agent).

    Velocity mode: the setpoint is where the vehicle would be half a planner period ahead at v,
    with feed-forward v.  The position term of eq 6 is odd in the error e = p_ref - p, and e runs
    from +v dt/2 to -v dt/2 over the period, so it pulls forward and back about equally and the
    vehicle flies at about v (tests/test_env.py measures it)."""
    keys = ACTION_KEYS[mode][:-1]
    try:                                    # the fast path: every action well formed
        acts = [actions[name] for name in agents]
        vecs = [np.array([a[k] for a in acts], dtype=float) for k in keys]
        spray = np.array([a["spray"] for a in acts]).reshape(len(agents)).astype(bool)
        ok = all(v.shape == (len(agents), 2) and np.isfinite(v).all() for v in vecs)
    except (KeyError, TypeError, ValueError, IndexError):
        ok = False
    if not ok:
        _refuse(actions, agents, mode, keys)
    if mode == "velocity":
        v = vecs[0]
        return Commands(p_ref=obs.p + v * (0.5 * planner_dt_s), v_ff=v, spray=spray)
    return Commands(p_ref=vecs[0], v_ff=vecs[1], spray=spray)


def _refuse(actions: dict, agents: list[str], mode: str, keys: tuple[str, ...]) -> None:
    """Find the first bad action and raise a ValueError naming its agent."""
    for name in agents:
        act = actions.get(name)
        if act is None:
            raise ValueError(f"no action for agent {name!r}")
        try:
            for key in keys:
                v = np.asarray(act[key], dtype=float).reshape(-1)
                if v.shape != (2,) or not np.all(np.isfinite(v)):
                    raise ValueError(f"agent {name!r}: action {key} must be 2 finite numbers, "
                                     f"got {act[key]!r}")
            if np.asarray(act["spray"]).size != 1:
                raise ValueError(f"agent {name!r}: spray must be one 0/1 value, got {act['spray']!r}")
        except (KeyError, TypeError, IndexError) as exc:
            raise ValueError(f"agent {name!r}: action {act!r} is not a {mode} action "
                             f"({type(exc).__name__}: {exc})") from None
    raise ValueError(f"actions for {len(agents)} agents could not be read as {mode} actions")
