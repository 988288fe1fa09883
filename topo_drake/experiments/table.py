"""Table columns shared by the experiments: grasp counts, GLI shares and verification."""

from __future__ import annotations

from topo_drake.constants import GLI_LINKED, GLI_PARTIAL
from topo_drake.experiments.records import RunRecord


def pct(x: float) -> str:
    return f"{100 * x:.0f} %"


def grasp_columns(r: RunRecord) -> dict:
    return {
        "start poses": r.start_poses,
        "rejected": r.rejected,
        "hypotheses": r.hypotheses,
        f"GLI>={GLI_PARTIAL}": pct(r.gli_share(GLI_PARTIAL)),
        f"GLI>={GLI_LINKED}": pct(r.gli_share(GLI_LINKED)),
        "median GLI": r.median_gli(),
        f"smoothed GLI>={GLI_LINKED}": pct(r.smoothed_share(GLI_LINKED)),
        "retried": sum(t > 1 for t in r.tries),
        **verify_columns(r),
        "time (s)": round(r.seconds, 1),
    }


def verify_columns(r: RunRecord) -> dict:
    """caged / held / cage-held shares and the AUC of GLI for each (empty when not verified)."""
    if not r.verification:
        return {}
    from topo_drake.verify.summary import summary_row

    row = summary_row(r.verification)
    return {k: row[k] for k in ("caged", "held", "cage-held", "AUC caged", "AUC held", "AUC cage-held")}
