"""``python -m quadmpc``: the same command line as the ``quadmpc`` script."""

from quadmpc.cli import main

if __name__ == "__main__":
    main()
