"""``python -m studies.chapter2 [--quick] [--seed S] [--out DIR]``: this study alone."""

from studies.chapter2.study import main

if __name__ == "__main__":
    raise SystemExit(main())
