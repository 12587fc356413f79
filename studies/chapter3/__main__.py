"""``python -m studies.chapter3 [--quick] [--seed S] [--out DIR]``: this study alone."""

from studies.chapter3.study import main

if __name__ == "__main__":
    raise SystemExit(main())
