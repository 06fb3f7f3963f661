"""``python -m acomms_sim`` does what the ``acomms-sim`` console script does."""

from acomms_sim.cli import main

main()
