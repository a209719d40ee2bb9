"""S.R. of evaluation results on the pits the full-throttle straight climb escapes and on the others.

    python benchmarks/beyond_straight.py RESULT.json [RESULT.json ...]

Each RESULT is a ``mudpit evaluate --out`` file on interp or extrap; the straight climb's own outcomes
come from the committed report cache (docs/results/report/eval/straight.SET.json). The report's
"Beyond the straight climb" section computes the same split, with intervals, for the report's runs.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

CACHE = Path(__file__).resolve().parents[1] / "docs" / "results" / "report" / "eval"


def split(result: dict) -> tuple[float, float, int]:
    straight = json.loads((CACHE / f"straight.{result['set']}.json").read_text())
    escaped = {e["scenario"] for e in straight["episodes"] if e["success"]}
    inside = [e["success"] for e in result["episodes"] if e["scenario"] in escaped]
    beyond = [e["success"] for e in result["episodes"] if e["scenario"] not in escaped]
    return (
        100 * sum(inside) / len(inside),
        100 * sum(beyond) / len(beyond),
        len(beyond) // len(result["seeds"]),
    )


def main() -> None:
    for path in sys.argv[1:]:
        result = json.loads(Path(path).read_text())
        inside, beyond, n = split(result)
        print(
            f"{path}: S.R. {result['aggregate']['sr_pct']['mean']:.2f} %; on the straight climb's pits "
            f"{inside:.1f} %, on the {n} others {beyond:.1f} %"
        )


if __name__ == "__main__":
    main()
