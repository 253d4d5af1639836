"""Allow ``python -m frogcli``."""

from frogcli.cli import main

main()
