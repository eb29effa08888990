"""Names of before the world's step (issue 18), kept for their importers: the compiled planners
take the front geometry and the power model from here (each is the one implementation in its
module)."""
from vehicle_sim.world.ellipse import (nearest_point, perimeter, signed_distance,  # noqa: F401
                                       to_fire_frame)
from vehicle_sim.world.power import power_w  # noqa: F401
