"""``python -m egonav.cli``: the same as the ``egonav`` command."""

from egonav.cli import main

main()
