"""Shared by the scenario and CLI tests: the PNG signature, the figure files a
run writes, and a minimal valid scenario (planar 2-link against a wall)."""

PNG = b"\x89PNG\r\n\x1a\n"
FIGURES = ["tracking.png", "force.png", "parameters.png", "lyapunov.png", "torques.png", "overview.png"]


def minimal_scenario(duration: float) -> str:
    return f"""
duration = {duration}
[robot]
name = "planar2"
[surface]
type = "line"
point = [1.2, 0.0]
normal = [-1.0, 0.0]
[initial]
x_p0 = [-0.2]
q_guess = [0.88, -1.67]
[force]
value = 10.0
"""
