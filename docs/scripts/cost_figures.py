"""The figures of cost-ladder folders drawn again from their cost.json, without repeating a run.

    python docs/scripts/cost_figures.py COST_DIR [COST_DIR ...]
"""
from __future__ import annotations

import sys

from runtime.plots import cost as cost_plots
from runtime.studies.cost.report import CostReport


def main(argv=None) -> int:
    folders = list(sys.argv[1:] if argv is None else argv)
    if not folders:
        print("usage: python docs/scripts/cost_figures.py COST_DIR [COST_DIR ...]", file=sys.stderr)
        return 2
    for d in folders:
        for p in cost_plots.write_figures(CostReport.from_files(d), d):
            print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
