"""Run ``frog ARGS...`` whose image writes block once written, for Ctrl-C tests.

``python tests/interrupted_frog.py disparity ...`` is the real command line (its options,
``handle_errors``, the atomic writers), except that the writer of the disparity pipeline's
images sleeps after writing its (temporary) file: the test sees that file appear and
interrupts the command in the middle of an output, where a slow disk or a large file would.
"""

from __future__ import annotations

import time

import frogcli.pipelines.disparity as disparity
from frogcli.cli import main

_write_image = disparity.write_image


def _write_then_block(path, image) -> None:
    _write_image(path, image)
    # Short sleeps, not one long one: a SIGINT the kernel hands to one of OpenCV's worker
    # threads sets Python's flag without waking the main thread's sleep, which would then
    # hold the interrupt for the whole sleep (seen once in a loaded full-suite run).
    for _ in range(600):
        time.sleep(0.1)


if __name__ == "__main__":
    disparity.write_image = _write_then_block
    main()
