"""``python -m hysfuzz``: the command-line interface of :mod:`hysfuzz.cli`."""

from hysfuzz.cli import main

if __name__ == "__main__":
    main(prog_name="hysfuzz")
