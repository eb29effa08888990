"""Names of before the world's step (issue 18), kept for their importers: the compiled planners
take the front geometry and the power model from here.  Each is the one implementation in its
module (``ellipse``, ``fire``, ``power``, ``step``)."""
from vehicle_sim.world.ellipse import (front_distance, front_distances, nearest_point,  # noqa: F401
                                       perimeter, signed_distance, to_fire_frame)
from vehicle_sim.world.fire import grow_rotated, spray_coverage  # noqa: F401
from vehicle_sim.world.power import power_w  # noqa: F401
from vehicle_sim.world.step import ResourceState, f32  # noqa: F401
