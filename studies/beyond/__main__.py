"""``python -m studies.beyond [--quick] [--seed S] [--out DIR]``: this study alone."""

from studies.beyond.study import main

if __name__ == "__main__":
    raise SystemExit(main())
