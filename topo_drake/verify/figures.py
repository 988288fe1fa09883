"""How well the Gauss linking score predicts the verdicts: ROC curves and a strip plot."""

from __future__ import annotations

import numpy as np

from topo_drake.verify.summary import VERDICTS, roc_auc, roc_curve, verdicts

_LABELS = {
    "caged": "caged (no escape)",
    "held": "held (friction 0.5)",
    "cage_held": "cage-held (friction 0.05)",
}


def gli_verdict_table(hypotheses) -> tuple[np.ndarray, dict]:
    """(max GLI (n,), {verdict: (n,) object array of True/False/None}) of the verified
    hypotheses (dicts or GraspHypothesis objects)."""
    g, v = [], {k: [] for k in VERDICTS}
    for h in hypotheses:
        ver = h.get("verification") if isinstance(h, dict) else getattr(h, "verification", None)
        if not ver:
            continue
        g.append(float(h["max_gauss_linking"] if isinstance(h, dict) else h.max_gauss_linking))
        for k, b in verdicts(ver).items():
            v[k].append(b)
    return np.array(g), {k: np.array(x, dtype=object) for k, x in v.items()}


def plot_gli_verdicts(hypotheses, title: str = "GLI against the verdicts"):
    """A figure: left, the ROC curve of max GLI for each verdict (AUC in the legend); right,
    max GLI of every verified hypothesis, split by verdict (yes / no), jittered."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g, v = gli_verdict_table(hypotheses)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4.2))
    ax.plot([0, 1], [0, 1], color="0.7", lw=1, ls="--")
    rng = np.random.default_rng(0)
    ticks, labels = [], []
    for i, k in enumerate(VERDICTS):
        known = np.array([b is not None for b in v[k]], dtype=bool)
        y = np.array([bool(b) for b in v[k][known]], dtype=bool)
        s = g[known]
        fpr, tpr = roc_curve(s, y)
        auc = roc_auc(s, y) if len(s) else float("nan")
        if len(fpr):
            ax.step(fpr, tpr, where="post", label=f"{_LABELS[k]}: AUC {auc:.2f}")
        for j, (name, mask) in enumerate((("yes", y), ("no", ~y))):
            x = 3 * i + j
            bx.scatter(
                x + rng.uniform(-0.2, 0.2, int(mask.sum())),
                s[mask],
                s=12,
                alpha=0.7,
                color=f"C{i}",
                marker="o" if name == "yes" else "x",
            )
            ticks.append(x)
            labels.append(f"{name} ({int(mask.sum())})")
        bx.text(3 * i + 0.5, -0.16, k.replace("_", "-"), transform=bx.get_xaxis_transform(), ha="center")
    ax.set_xlabel("false positive rate")
    ax.set_ylabel("true positive rate")
    ax.set_title("ROC of max GLI")
    ax.legend(loc="lower right", fontsize=8)
    bx.set_xticks(ticks, labels, fontsize=8)
    bx.set_ylabel("max GLI")
    bx.set_title(f"{len(g)} verified hypotheses")
    fig.suptitle(title)
    fig.tight_layout()
    return fig
