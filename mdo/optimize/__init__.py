"""Optimisation: AIDEA and MP-AIDEA (pure algorithm), the eq. 5 penalty, archive clustering, the AIDEA driver."""
from mdo.optimize.aidea import AIDEAResult, Archive, aidea
from mdo.optimize.clustering import Cluster, mean_shift, rank_clusters
from mdo.optimize.options import PRESETS, AIDEAOptions
from mdo.optimize.penalty import PenaltyLayout

__all__ = ["aidea", "AIDEAResult", "Archive", "AIDEAOptions", "PRESETS", "Cluster", "mean_shift",
           "rank_clusters", "PenaltyLayout", "AIDEADriver", "SupportsDesignBatch", "IpoptDriver"]


def __getattr__(name):
    # the driver imports OpenMDAO; keep `import mdo.optimize` light for the pure algorithm
    if name in ("AIDEADriver", "SupportsDesignBatch", "BatchEvaluator"):  # BatchEvaluator: deprecated name
        from mdo.optimize import driver

        return getattr(driver, name)
    if name == "IpoptDriver":  # needs the optional 'ipopt' extra when instantiated
        from mdo.optimize.ipopt import IpoptDriver

        return IpoptDriver
    raise AttributeError(name)
