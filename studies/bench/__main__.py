"""``python -m studies.bench [--quick] ...``: every benchmark, one after another, at full size
(unless ``--quick``); the exit status is the worst of theirs."""

import sys

from studies.bench import abcd, certificates, monte_carlo, mpc, plants, trajopt

BENCHMARKS = (trajopt, monte_carlo, abcd, plants, certificates, mpc)


def main(argv=None) -> int:
    arguments = list(sys.argv[1:] if argv is None else argv)
    return max(benchmark.main(arguments) for benchmark in BENCHMARKS)


if __name__ == "__main__":
    raise SystemExit(main())
