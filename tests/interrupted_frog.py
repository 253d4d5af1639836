"""Run ``frog ARGS...`` whose image writes block once written, for Ctrl-C tests.

``python tests/interrupted_frog.py disparity ...`` is the real command line (its options,
``handle_errors``, the atomic writers), except that the writer of the disparity pipeline's
images sleeps after writing its (temporary) file: the test sees that file appear and
interrupts the command in the middle of an output, where a slow disk or a large file would.
"""

from __future__ import annotations

import signal
import time

import frogcli.pipelines.disparity as disparity
from frogcli.cli import main

_write_image = disparity.write_image


def _write_then_block(path, image) -> None:
    _write_image(path, image)
    time.sleep(60)


if __name__ == "__main__":
    # A shell without job control starts background commands (`make test &`, nohup) with
    # SIGINT ignored, and Python then installs no KeyboardInterrupt handler: this frog
    # would never see the test's Ctrl-C. Give it the handler an interactive frog has.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    disparity.write_image = _write_then_block
    main()
