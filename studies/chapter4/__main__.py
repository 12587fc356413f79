"""``python -m studies.chapter4 [--quick] [--seed S] [--out DIR]``: this study alone."""

from studies.chapter4.study import main

if __name__ == "__main__":
    raise SystemExit(main())
