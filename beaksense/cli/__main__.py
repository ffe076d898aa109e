"""``python -m beaksense.cli``: the same as the ``beaksense`` console script."""

from beaksense.cli.main import main

main()
