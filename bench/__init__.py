"""Benchmarks, run by `make bench` (`python -m bench`): each module in bench.__main__.MODULES has a
`run()` that prints its figures as aligned text lines."""
