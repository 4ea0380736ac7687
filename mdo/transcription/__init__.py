"""Controls on Chebyshev nodes, Phase and Trajectory groups (multiple and single shooting),
linkage, heuristic initialisation, refinement and time histories."""
from mdo.transcription.controls import Interpolant, SegmentControls, cgl_nodes, interpolate
from mdo.transcription.guess import get_guess, set_guess, single_to_multiple
from mdo.transcription.heuristic import PhaseLaw, heuristic_guess
from mdo.transcription.history import simulate, time_history, write_csv
from mdo.transcription.phase import Phase
from mdo.transcription.refine import RefinementReport, refine
from mdo.transcription.trajectory import Trajectory
from mdo.transcription.transcriptions import MultipleShooting, SingleShooting

__all__ = ["Phase", "Trajectory", "MultipleShooting", "SingleShooting", "cgl_nodes", "interpolate", "Interpolant", "SegmentControls",
           "get_guess", "set_guess", "single_to_multiple", "PhaseLaw", "heuristic_guess", "simulate",
           "time_history", "write_csv", "refine", "RefinementReport"]
