"""`python -m nnltl`: the Hydra app (bad input, Hydra's included, is one line and exit 2)."""

from nnltl.run.app import cli

if __name__ == "__main__":
    cli()
