"""Lines of Python in vehicle_sim/ and mission/ at some commits: the physics-and-planner core
(issue 18's "written once" scope) apart from the rest (MAVLink stack, lab, CLIs, testing API),
and the whole split by kind (code, docstring, comment, blank), so that a cut shows where it fell.

    python docs/data/core_lines.py [REV ...]      (default: 24817f4, issue 18 filed; HEAD)

The core is the world (vehicle_sim's physics modules: their flat layout before the "rooms" move,
vehicle_sim/world/ after), the planners (mission/planner/), the compiled loop
(mission/link/engine.py) and the RL environments (mission/env/).  A docstring line is one of a
module's, class's or function's docstring; a comment line holds only a comment.
"""
import ast
import re
import subprocess
import sys

FLAT_WORLD = r"vehicle_sim/(_kernels|_jit_cache|world|fire|ellipse|kinematics|power|sensors|resources|rothermel|spread|wind)\.py"
CORE = re.compile(rf"^({FLAT_WORLD}|vehicle_sim/world/.*\.py|mission/planner/.*\.py|mission/link/engine\.py|mission/env/.*\.py)$")
KINDS = ("code", "doc", "comment", "blank")


def kinds(src: str) -> dict[str, int]:
    """How many of ``src``'s lines are code, docstring, comment-only and blank."""
    lines = src.split("\n")[:src.count("\n")]
    kind = ["blank" if not s.strip() else "comment" if s.strip().startswith("#") else "code"
            for s in lines]
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            first = node.body[0] if node.body else None
            if (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
                    and isinstance(first.value.value, str)):
                kind[first.lineno - 1:first.end_lineno] = ["doc"] * (first.end_lineno - first.lineno + 1)
    return {k: kind.count(k) for k in KINDS}


def lines(rev: str) -> tuple[int, int, dict[str, int]]:
    files = subprocess.run(["git", "ls-tree", "-r", "--name-only", rev], capture_output=True,
                           text=True, check=True).stdout.split()
    core = rest = 0
    by_kind = dict.fromkeys(KINDS, 0)
    for f in files:
        if not re.match(r"^(vehicle_sim|mission)/.*\.py$", f):
            continue
        src = subprocess.run(["git", "show", f"{rev}:{f}"], capture_output=True, text=True,
                             check=True).stdout
        n = src.count("\n")
        if CORE.match(f):
            core += n
        else:
            rest += n
        for k, v in kinds(src).items():
            by_kind[k] += v
    return core, rest, by_kind


if __name__ == "__main__":
    for rev in sys.argv[1:] or ["24817f4", "HEAD"]:
        core, rest, by_kind = lines(rev)
        print(f"{rev}: core {core:,}  rest {rest:,}  total {core + rest:,}  ("
              + ", ".join(f"{k} {v:,}" for k, v in by_kind.items()) + ")")
