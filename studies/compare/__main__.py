"""``python -m studies.compare [--quick] [--seed S] [--out DIR]``: this study alone."""

from studies.compare.study import main

if __name__ == "__main__":
    raise SystemExit(main())
