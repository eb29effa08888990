"""Lines of Python in vehicle_sim/ and mission/ at two commits, the physics-and-planner core
(issue 18's "written once" scope) apart from the rest (MAVLink stack, lab, CLIs, testing API).

    python docs/data/core_lines.py [BEFORE [AFTER]]      (default: 24817f4, issue 18 filed; HEAD)

The core is the world (vehicle_sim's physics modules: their flat layout before the "rooms" move,
vehicle_sim/world/ after), the planners (mission/planner/), the compiled loop
(mission/link/engine.py) and the RL environments (mission/env/).
"""
import re
import subprocess
import sys

FLAT_WORLD = r"vehicle_sim/(_kernels|_jit_cache|world|fire|ellipse|kinematics|power|sensors|resources|rothermel|spread|wind)\.py"
CORE = re.compile(rf"^({FLAT_WORLD}|vehicle_sim/world/.*\.py|mission/planner/.*\.py|mission/link/engine\.py|mission/env/.*\.py)$")


def lines(rev: str) -> tuple[int, int]:
    files = subprocess.run(["git", "ls-tree", "-r", "--name-only", rev], capture_output=True,
                           text=True, check=True).stdout.split()
    core = rest = 0
    for f in files:
        if not re.match(r"^(vehicle_sim|mission)/.*\.py$", f):
            continue
        n = subprocess.run(["git", "show", f"{rev}:{f}"], capture_output=True, text=True,
                           check=True).stdout.count("\n")
        if CORE.match(f):
            core += n
        else:
            rest += n
    return core, rest


if __name__ == "__main__":
    revs = (sys.argv[1:] + ["24817f4", "HEAD"][len(sys.argv[1:]):])[:2]
    for rev in revs:
        core, rest = lines(rev)
        print(f"{rev}: core {core:,}  rest {rest:,}  total {core + rest:,}")
