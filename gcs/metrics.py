"""Live mission metrics from the fleet table and the fused fires, in ``swarmfire run --json``'s
names and units (``mission.link.runner.MissionResult``).

Definitions (sim seconds, the vehicles' ``time_boot_ms``; areas m^2)
    fires_detected            fires with at least one detected FIRE_REPORT
    fires_under_mitigation    detected and not out (the runner's "burning & detected")
    fires_remaining           not out: scenario fire count - fires out with ``--scenario``, else
                              detected - out (fires nobody has seen cannot be counted)
    detection_time_s          the time the last fire was first detected (a fire's first
                              detected report, not before the mission start the mission layer
                              announces, NAMED_VALUE_INT ``SF_START``); None until every
                              scenario fire is detected (without a scenario: the latest first
                              detection so far)
    mission_time_s            the time the last fire went out; None until ``completed``
    completed                 every fire out (scenario: all of them detected and out; without a
                              scenario: at least one detected and every detected one out)
    burnt_area_m2             sum over fires of the fused peak area (undetected scenario fires
                              count with their initial area)
    fer                       (sum peak area - sum initial area) / sum initial area, where the
                              initial areas are the scenario's (pi a0 b0, ``fer_basis`` =
                              "scenario") with ``--scenario``, else the fused first-seen areas
                              (``fer_basis`` = "first_seen"; a fire is already larger when first
                              seen, so this under-states the paper's FER)
    swarms_searching/quenching  swarms grouped by the ``SF_SWARM`` the mission layer announces;
                              a swarm is quenching when any member is (quenching or
                              approaching a fire counts as mitigation, as the planner's
                              phase_counts), else searching when any member searches; None
                              when no swarm was announced
    vehicles_by_phase         vehicle count per phase (see ``gcs.fleet.infer_phase``)
"""
from __future__ import annotations

import math

__all__ = ["mission_metrics", "fire_rows"]


def _r(x, n=3):
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else round(float(x), n)


def _detected_at(track, start_s: float | None) -> float | None:
    """A fire's detection time: its first detected report, not before the mission's start (the
    mission layer's rule: a fire already seen during the set-up is detected at the start)."""
    t = track.first_detection_s
    return t if t is None or start_s is None else max(t, start_s)


def fire_rows(fusion, scenario=None, now_sim: float | None = None,
              mission_start_s: float | None = None) -> list[dict]:
    """One dict per fire, the runner's ``FireResult`` names first, then the estimate."""
    rows = []
    ids = set(t.fire_id for t in fusion)
    n_scn = scenario.n_fires if scenario is not None else 0
    ids |= set(range(n_scn))
    for j in sorted(ids):
        tr = fusion.tracks.get(j)
        init = None
        truth_centre = None
        if j < n_scn:
            init = float(math.pi * scenario.fire_a0[j] * scenario.fire_b0[j])
            truth_centre = [float(scenario.fire_centres[j][0]), float(scenario.fire_centres[j][1])]
        detected = tr is not None and tr.detected
        row = {
            "index": j,
            "centre_m": None,
            "initial_area_m2": _r(init, 1) if init is not None else
            (_r(tr.first_area_m2, 1) if detected else None),
            "detection_time_s": _r(_detected_at(tr, mission_start_s)) if detected else None,
            "extinction_time_s": _r(tr.out_time_s) if detected and tr.out else None,
            "burnt_area_m2": _r(max(tr.peak_area_m2, init or 0.0), 1) if detected else _r(init, 1),
            "detected": detected,
            "out": bool(detected and tr.out),
            "out_reason": tr.out_reason if detected else None,
            "first_seen_area_m2": _r(tr.first_area_m2, 1) if detected else None,
            "area_m2": _r(tr.area_m2, 1) if detected else None,
            "semi_axes_m": None, "centre_ned_m": None, "std_m": None,
            "reporters": len(tr.reporters) if tr else 0,
            "current_reporters": tr.current_reporters(now_sim) if tr else 0,
            "n_reports": tr.n_reports if tr else 0,
            "last_seen_s": _r(tr.last_seen_s) if tr else None,
        }
        if detected and tr.centre_ne is not None:
            n, e = tr.centre_ne
            a, b = tr.axes
            row["centre_m"] = [_r(e, 2), _r(n, 2)]            # scenario frame: x east, y north
            row["centre_ned_m"] = [_r(n, 2), _r(e, 2)]
            row["semi_axes_m"] = [_r(a, 2), _r(b, 2)]
            row["axis_angle_rad"] = _r(tr.theta, 4)      # orientation of a, from east
            row["std_m"] = [_r(s, 2) for s in tr.std]
            if truth_centre is not None:
                row["centre_error_m"] = _r(math.hypot(e - truth_centre[0], n - truth_centre[1]), 2)
        if truth_centre is not None:                      # for scoring only, never fused
            row["scenario_centre_m"] = truth_centre
        rows.append(row)
    return rows


def mission_metrics(fleet, fusion, now: float, scenario=None, spray_range_m: float = 30.0) -> dict:
    detected = fusion.detected()
    n_out = sum(1 for f in detected if f.out)
    n_scn = scenario.n_fires if scenario is not None else None
    times = [f.sim_time_s for f in fleet if f.sim_time_s is not None]
    sim_time = max(times) if times else None
    if n_scn is not None:
        remaining = n_scn - n_out
        all_detected = len(detected) >= n_scn
        completed = all_detected and n_out >= n_scn
    else:
        remaining = len(detected) - n_out
        all_detected = bool(detected)
        completed = bool(detected) and n_out == len(detected)
    start = getattr(fleet, "mission_start_s", None)
    firsts = [_detected_at(f, start) for f in detected if f.first_detection_s is not None]
    detection_time = max(firsts) if firsts and all_detected else None
    outs = [f.out_time_s for f in detected if f.out and f.out_time_s is not None]
    mission_time = max(outs) if completed and outs else None

    # areas and FER
    if scenario is not None:
        init = [math.pi * a * b for a, b in zip(scenario.fire_a0, scenario.fire_b0)]
        peak = list(init)
        for f in detected:
            if f.fire_id < len(peak):
                peak[f.fire_id] = max(peak[f.fire_id], f.peak_area_m2)
            else:
                init.append(f.first_area_m2 or 0.0)
                peak.append(f.peak_area_m2)
        basis = "scenario"
    else:
        init = [f.first_area_m2 or 0.0 for f in detected]
        peak = [max(f.peak_area_m2, f.first_area_m2 or 0.0) for f in detected]
        basis = "first_seen"
    s_init, s_peak = float(sum(init)), float(sum(peak))
    fer = (s_peak - s_init) / s_init if s_init > 0 else None

    # phases and swarms
    by_phase: dict[str, int] = {}
    swarms: dict[int, set[str]] = {}
    for v in fleet:
        ph = v.phase(now, spray_range_m)
        by_phase[ph] = by_phase.get(ph, 0) + 1
        if v.swarm is not None:
            swarms.setdefault(v.swarm, set()).add(ph)
    if swarms:
        quenching = sum(1 for s in swarms.values() if s & {"quenching", "approaching"})
        searching = sum(1 for s in swarms.values()
                        if "searching" in s and not s & {"quenching", "approaching"})
    else:
        quenching = searching = None
    connected = sum(1 for v in fleet if not v.link_lost(now))
    return {
        "sim_time_s": _r(sim_time),
        "vehicles": len(fleet),
        "vehicles_connected": connected,
        "fires_detected": len(detected),
        "fires_under_mitigation": len(detected) - n_out,
        "fires_remaining": remaining,
        "fires_out": n_out,
        "swarms": len(swarms) if swarms else None,
        "swarms_searching": searching,
        "swarms_quenching": quenching,
        "vehicles_by_phase": dict(sorted(by_phase.items())),
        "detection_time_s": _r(detection_time),
        "mission_time_s": _r(mission_time),
        "completed": bool(completed),
        "fer": _r(fer, 5),
        "fer_basis": basis,
        "burnt_area_m2": _r(s_peak, 1),
        "initial_area_m2": _r(s_init, 1),
    }
