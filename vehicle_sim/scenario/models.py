"""Physical parameters of the world and the vehicles, read from a scenario's model tables."""
from __future__ import annotations

from dataclasses import dataclass

from vehicle_sim.world import fire as fire_model
from vehicle_sim.world import rothermel
from vehicle_sim.scenario.keys import FUEL_CONSTANTS, MOISTURES
from vehicle_sim.scenario.schema import Scenario, ScenarioError
from vehicle_sim.world.spread import WindSpread

__all__ = ["PhysicsParams", "QUENCH_MODELS"]

# [quench] model: "paper" (a sprayed fire does not spread) or "coupled" (the first reading); the
# fire.py docstring and docs/parameters.md say more.
QUENCH_MODELS = ("paper", "coupled")


@dataclass(frozen=True)
class PhysicsParams:
    # area
    width_m: float
    height_m: float
    altitude_m: float
    # fire spread, eqs 1-2
    spread_rate_mps: float            # R
    flame_length_m: float
    # quench, eqs 9-13
    critical_flow_rate: float         # CF [kg m^-2 s^-1]
    quench_rate_m2ps: float           # r_q = W_r / CF
    spray_swath_m: float
    spray_range_m: float
    quench_model: str                 # QUENCH_MODELS
    # UAV, eqs 5-7
    lam: float                        # lambda [1/s]
    tau_m: float
    cruise_speed_mps: float           # V0
    max_speed_mps: float              # airframe limit on |v_r|
    quench_speed_mps: float
    # sensors, eq 8
    ambient_temperature_k: float
    front_excess_temperature_k: float
    temperature_decay_length_m: float
    temperature_noise_k: float
    dtdt_noise_k_per_s: float
    sigma_m: float
    gamma: float
    sensing_radius_m: float
    # time
    physics_dt_s: float
    planner_dt_s: float
    time_cap_s: float
    # fire model ([fire_model], docs/wind.md): "paper" (eqs 1-2) or "wind_ellipse"
    fire_model: str = "paper"
    wind_spread: WindSpread | None = None

    @classmethod
    def from_scenario(cls, scn: Scenario) -> "PhysicsParams":
        area, fs, q, uav, sen, sim = (scn.section(name) for name in (
            "area", "fire_spread", "quench", "uav", "sensors", "simulation"))
        flame = fs.positive("flame_length_m")
        intensity = fire_model.fireline_intensity(fs.positive("alpha"), fs.float("beta"), flame)
        R = fire_model.spread_rate(intensity, fs.positive("heat_of_combustion_kj_per_kg"),
                                   fs.positive("fuel_load_kg_per_m2"))
        cf = fire_model.critical_flow_rate(q.positive("c"), q.float("nu"), flame)
        rq = fire_model.quench_area_rate(q.positive("water_rate_kg_per_s"), cf)
        physics_dt = sim.positive("physics_dt_s", hi=1.0)
        planner_dt = sim.float("planner_dt_s", lo=physics_dt, hi=10.0)
        steps = planner_dt / physics_dt
        if abs(steps - round(steps)) > 1e-9:
            raise ScenarioError(
                f"{scn.path}: [simulation] planner_dt_s: expected a whole multiple of physics_dt_s "
                f"({physics_dt}), got {planner_dt}")
        fire_kind, wind_spread = _fire_model(scn)
        gamma = sen.positive("gamma", hi=1.0, hi_open=True)
        return cls(
            width_m=scn.width_m, height_m=scn.height_m,
            altitude_m=area.positive("flight_altitude_m"),
            spread_rate_mps=R, flame_length_m=flame, critical_flow_rate=cf, quench_rate_m2ps=rq,
            spray_swath_m=q.positive("spray_swath_m"),
            spray_range_m=q.positive("spray_range_m"),
            quench_model=q.choice("model", QUENCH_MODELS),
            lam=uav.positive("lambda_per_s"),
            tau_m=uav.positive("tau_m"),
            cruise_speed_mps=uav.positive("cruise_speed_mps"),
            max_speed_mps=uav.float("max_speed_mps", lo=uav.float("cruise_speed_mps")),
            quench_speed_mps=uav.positive("quench_speed_mps"),
            ambient_temperature_k=sen.positive("ambient_temperature_k"),
            front_excess_temperature_k=sen.float("front_excess_temperature_k", lo=0.0),
            temperature_decay_length_m=sen.positive("temperature_decay_length_m"),
            temperature_noise_k=sen.float("temperature_noise_k", lo=0.0),
            dtdt_noise_k_per_s=sen.float("dtdt_noise_k_per_s", lo=0.0),
            sigma_m=sen.positive("sigma_m"),
            gamma=gamma,
            sensing_radius_m=sen.positive("sensing_radius_m"),
            physics_dt_s=physics_dt, planner_dt_s=planner_dt,
            time_cap_s=sim.float("time_cap_s", lo=planner_dt),
            fire_model=fire_kind, wind_spread=wind_spread,
        )

    @property
    def spread_under_spray(self) -> bool:
        """Does a fire keep spreading while a UAV sprays it?  (only in the "coupled" model)"""
        return self.quench_model == "coupled"

    @property
    def substeps(self) -> int:
        return int(round(self.planner_dt_s / self.physics_dt_s))


def _fire_model(scn: Scenario) -> tuple[str, WindSpread | None]:
    """``[fire_model]``: absent or ``model = "paper"``: eqs 1-2 from ``[fire_spread]``;
    ``"wind_ellipse"``: the fuel bed's constants of ``spread.WindSpread`` (docs/parameters.md)."""
    if "fire_model" not in scn.data:
        if "wind" in scn.data:
            raise ScenarioError(f"{scn.path}: [wind]: the wind drives only the wind-driven fire "
                                f"model; add [fire_model] model = \"wind_ellipse\"")
        return "paper", None
    fm = scn.section("fire_model")
    model = fm.choice("model", fire_model.FIRE_MODELS)
    if model == "paper":
        if "wind" in scn.data:
            raise ScenarioError(f"{scn.path}: [wind]: [fire_model] model = \"paper\" ignores the "
                                f"wind; use model = \"wind_ellipse\"")
        return model, None
    return model, _wind_spread(scn, fm)


_CONSTANTS = FUEL_CONSTANTS[:4]     # the wind adjustment factor is optional in both forms


def _wind_spread(scn: Scenario, fm) -> WindSpread:
    """The fuel bed of a wind-driven scenario, in one of two forms: a standard fuel model and its
    moistures (Rothermel 1972 computed by ``vehicle_sim.world.rothermel``), or the four constants
    themselves (e.g. from pyretechnics, docs/data/pyretechnics_fuel.py), never both."""
    given = [k for k in _CONSTANTS if k in fm]
    name = fm.str("fuel_model")
    if given and any(k in fm for k in MOISTURES):
        raise ScenarioError(f"{scn.path}: [fire_model]: give the fuel model's moistures "
                            f"({', '.join(MOISTURES)}) or its constants ({', '.join(given)}), "
                            f"not both")
    if given:
        c = dict(no_wind_rate_mps=fm.positive("no_wind_rate_mps"),
                 wind_factor_coefficient=fm.float("wind_factor_coefficient", lo=0.0),
                 wind_factor_exponent=fm.float("wind_factor_exponent", lo=0.0),
                 max_midflame_wind_mps=fm.positive("max_midflame_wind_mps"))
        waf = fm.float("wind_adjustment_factor", lo=0.0, hi=1.0)
    else:
        if name not in rothermel.FUEL_MODELS:
            raise ScenarioError(f"{scn.path}: [fire_model] fuel_model: expected one of the 40 "
                                f"standard fuel models of Scott & Burgan (2005) "
                                f"({', '.join(rothermel.FUEL_MODELS)}), got {name!r}")
        bed = rothermel.FuelBed(name, *(fm.float(k, lo=0.0, hi=5.0) for k in MOISTURES))
        c = rothermel.fire_behaviour(bed)
        if not c["no_wind_rate_mps"] > 0.0:
            raise ScenarioError(f"{scn.path}: [fire_model]: {name} does not burn at these "
                                f"moistures (dead fuel moisture at or above extinction)")
        waf = (fm.float("wind_adjustment_factor", lo=0.0, hi=1.0)
               if "wind_adjustment_factor" in fm else rothermel.unsheltered_waf(bed.depth_ft))
    return WindSpread(fuel_model=name, wind_adjustment_factor=waf, **c)
