"""`python -m rrrt_runtime ...` works like `rrrt ...`."""
from .cli import console

console()
