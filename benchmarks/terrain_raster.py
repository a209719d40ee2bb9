"""How long rasterising a whole scenario set's adhesion takes (prints figures; not a test).

python benchmarks/terrain_raster.py [--set train]
"""

import argparse
import time

from mudpit.terrain.scenarios import SET_NAMES, build_bank, scenario_set


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--set", default="train", choices=SET_NAMES)
    args = parser.parse_args()
    scenarios = scenario_set(args.set)
    build_bank(scenarios[:2])  # warm-up: imports, first JAX dispatch
    t0 = time.perf_counter()
    bank = build_bank(scenarios)
    bank.sat.block_until_ready()
    dt = time.perf_counter() - t0
    ny, nx = bank.grid.shape
    cells = len(bank) * ny * nx
    print(f"set={args.set} scenarios={len(bank)} grid={ny}x{nx} @ {bank.grid.cell_m} m")
    print(
        f"rasterise + summed-area tables: {dt:.2f} s ({cells / dt / 1e6:.1f} M cells/s, "
        f"{bank.sat.nbytes / 2**20:.0f} MiB)"
    )


if __name__ == "__main__":
    main()
