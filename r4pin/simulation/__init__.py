"""The sampled closed-loop simulation: the 10 kHz loop (:mod:`.loop`: :func:`simulate`,
:func:`check_trajectory`), one run's two loops chunk by chunk (:mod:`.run`) and its compiled run
(:mod:`.sampled_loop`), the recording of a run
(:mod:`.recording`, :mod:`.result_stream`), its results saved with their configuration (:mod:`.results`), the
tracking metrics (:mod:`.metrics`) and the compilation of the kernels ahead of use (:mod:`.warmup`). It may
import the base modules, :mod:`r4pin.robot`, :mod:`r4pin.models`, :mod:`r4pin.trajectories` and
:mod:`r4pin.control`.
"""

from .loop import check_trajectory, simulate

__all__ = ["simulate", "check_trajectory"]
