"""Several analyses of one trajectory in a single pass over its frames.

Each frame is read once, and analyses that need the periodic triangulation
(:class:`VelocityGradient`, :class:`JammedClusters`) share it, so that running both costs
about one Delaunay triangulation per frame instead of two.
"""
from __future__ import annotations

from MDAnalysis.lib.log import ProgressBar

from ..errors import InputError


def run_together(analyses, start=None, stop=None, step=None, frames=None, verbose=False):
    """Run ``analyses`` (MDAnalysis ``AnalysisBase`` objects) over the same frames, serially.

    Equivalent to calling ``.run(start, stop, step, frames)`` on each; for parallel runs, call
    ``.run(backend="multiprocessing", n_workers=...)`` on each instead. Returns ``analyses``.
    """
    if not analyses:
        raise InputError("analyses: give at least one analysis to run")
    trajectory = analyses[0]._trajectory
    if any(a._trajectory is not trajectory for a in analyses):
        raise InputError("analyses: run_together needs analyses of the same trajectory")
    # The AnalysisBase protocol, as AnalysisBase.run follows it for one analysis.
    for analysis in analyses:
        analysis._setup_frames(trajectory, start=start, stop=stop, step=step, frames=frames)
        analysis._prepare()
    for index, ts in enumerate(ProgressBar(analyses[0]._sliced_trajectory, verbose=verbose)):
        for analysis in analyses:
            analysis._frame_index = index
            analysis._ts = ts
            analysis.frames[index] = ts.frame
            analysis.times[index] = ts.time
            analysis._single_frame()
    for analysis in analyses:
        analysis._conclude()
    return analyses
