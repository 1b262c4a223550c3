# Type stub of the compiled data plane (_plane.pyx); the docstrings there say what each does.
from typing import Callable

from ._pipeline import Stream


def rmw_implementation() -> str: ...


class Plane:
    fast_messages: int
    slow_messages: int
    errors: int
    running: bool

    def __init__(self, context: int,
                 inputs: tuple[tuple[int, tuple[int, ...]], ...], fix: int,
                 slow: Callable[[int, bytes], None], follow: Callable[[], Stream | None],
                 event: Callable[[int, int, int, int, int], None],
                 failed: Callable[[str], bool],
                 tf: Callable[[], int] | None = None) -> None: ...
    def start(self) -> None: ...
    def run(self) -> None: ...
    def request_stop(self) -> None: ...
    def stop(self) -> None: ...
    def hold(self) -> None: ...
    def release(self, stream: Stream | None) -> None: ...
