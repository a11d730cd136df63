"""dnarig.torch tests: torch comes with the [torch] extra (./test.sh installs the CPU wheel).

One intra-op thread: on a shared 2-core machine OpenMP's spinning threads make small tensor
operations tens of times slower, and results do not depend on it.
"""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch", reason="dnarig[torch] is not installed (./test.sh installs it)")
torch.set_num_threads(1)
