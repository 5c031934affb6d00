"""``python -m aero_env.kernels``: compile (or load) the kernels now."""

from aero_env.kernels.warmup import warm_up

print(f"serial kernel: {warm_up():.1f} s; parallel kernel: {warm_up(parallel=True):.1f} s")
