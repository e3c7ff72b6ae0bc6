import sys

from jaxfatigue_launcher import main

sys.exit(main())  # `python -m jaxfatigue`: JAX is imported already, so no cache
