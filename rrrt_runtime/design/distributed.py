"""Where a Pareto search's evaluations run: an Evaluator maps a module-level function over picklable
items (batches of designs with the pickled problem, pareto.py) and returns the results in order.
The serial one runs them here, in this process."""
from collections.abc import Callable, Iterable
from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class Evaluator(Protocol):
    """What rrrt.pareto needs of an evaluator."""

    def map(self, function: Callable[[Any], Any], items: Iterable[Any]) -> list[Any]:
        """[function(item) for item in items], in the order of `items`."""
        ...

    def close(self) -> None:
        """Release what it holds (workers, connections)."""
        ...


class SerialEvaluator:
    """Every item in turn, in this process."""

    def map(self, function: Callable[[Any], Any], items: Iterable[Any]) -> list[Any]:
        """[function(item) for item in items]."""
        return [function(item) for item in items]

    def close(self) -> None:
        """Nothing to release."""
