"""`python -m rrrt_runtime ...` works like `rrrt ...`."""
import sys

from .cli import main

sys.exit(main())
