"""Draws docs/img/lstm_step_graph.svg: the computational graph of one LSTM step (L1)-(L7), with
the two paths by which the error reaches c_{t-1} (B8) highlighted.  Run from the repository root:
``python docs/img/lstm_step_graph.py`` (needs matplotlib)."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyArrowPatch  # noqa: E402

NODES = {  # name: (x, y, label, kind)
    "c_prev": (0.6, 5.2, r"$c_{t-1}$", "state"),
    "h_prev": (0.6, 3.0, r"$h_{t-1}$", "state"),
    "x": (0.6, 1.2, r"$x_t$", "state"),
    "z": (2.4, 2.1, r"$z=W_{ih}x_t+W_{hh}h_{t-1}+b$", "op"),
    "i": (4.6, 3.9, r"$i_t=\sigma$ (L1)", "gate"),
    "f": (4.6, 5.2, r"$f_t=\sigma$ (L2)", "gate"),
    "g": (4.6, 2.6, r"$g_t=\tanh$ (L3)", "gate"),
    "o": (4.6, 1.0, r"$o_t=\sigma$ (L5)", "gate"),
    "fc": (6.6, 5.9, r"$f_t\odot c_{t-1}$", "op"),
    "ig": (6.6, 3.3, r"$i_t\odot g_t$", "op"),
    "c_new": (8.2, 4.6, r"$\tilde c_t$ (L4)", "op"),
    "h_new": (8.6, 1.6, r"$\tilde h_t=o_t\odot\tanh\tilde c_t$ (L6)", "op"),
    "c": (11.2, 5.2, r"$c_t=m\tilde c_t+(1-m)c_{t-1}$", "mask"),
    "h": (11.2, 3.0, r"$h_t=m\tilde h_t+(1-m)h_{t-1}$", "mask"),
    "y": (11.2, 0.9, r"$y_t=m\tilde h_t$ (L7)", "mask"),
}
STYLE = {"state": "#e8eef7", "op": "#ffffff", "gate": "#fff4d6", "mask": "#e9f5e9"}
EDGES = [  # (from, to, colour, label)
    ("x", "z", "k", ""), ("h_prev", "z", "k", ""),
    ("z", "i", "k", ""), ("z", "f", "k", ""), ("z", "g", "k", ""), ("z", "o", "k", ""),
    ("c_prev", "fc", "#c0392b", "path 1: through $f_t$"), ("f", "fc", "k", ""),
    ("i", "ig", "k", ""), ("g", "ig", "k", ""),
    ("fc", "c_new", "#c0392b", ""), ("ig", "c_new", "k", ""),
    ("c_new", "h_new", "k", ""), ("o", "h_new", "k", ""),
    ("c_new", "c", "#c0392b", ""), ("h_new", "h", "k", ""), ("h_new", "y", "k", ""),
    ("h_prev", "h", "#2c6fbb", ""),
]


def main(out=Path(__file__).with_suffix(".svg")):
    plt.rcParams["svg.fonttype"] = "path"
    fig, ax = plt.subplots(figsize=(12.5, 6.2))
    ax.set_xlim(-0.3, 13.4)
    ax.set_ylim(-0.2, 7.0)
    ax.axis("off")
    boxes = {}
    for name, (x, y, label, kind) in NODES.items():
        t = ax.text(x, y, label, ha="center", va="center", fontsize=12, zorder=3,
                    bbox=dict(boxstyle="round,pad=0.35", fc=STYLE[kind], ec="0.3", lw=1))
        boxes[name] = t
    fig.canvas.draw()                                  # lays out the boxes, so arrows can end at their edges
    for a, b, colour, _ in EDGES:
        lw = 2.4 if colour != "k" else 1.1
        ax.add_patch(FancyArrowPatch(NODES[a][:2], NODES[b][:2], arrowstyle="-|>", mutation_scale=14,
                                     color=colour, lw=lw, patchA=boxes[a].get_bbox_patch(),
                                     patchB=boxes[b].get_bbox_patch(), shrinkA=2, shrinkB=2, zorder=2))
    # path 2: around a padded step, c_{t-1} straight into c_t (the (1 - m) term of L7 / B8)
    ax.add_patch(FancyArrowPatch((0.6, 5.5), (11.2, 5.5), connectionstyle="arc3,rad=-0.18", arrowstyle="-|>",
                                 mutation_scale=14, color="#2c6fbb", lw=2.4, shrinkA=10, shrinkB=14, zorder=1))
    for gate, (x, y) in [("i", (4.6, 3.9)), ("f", (4.6, 5.2))]:      # peepholes read c_{t-1} (Graves 2012)
        ax.add_patch(FancyArrowPatch((0.9, 5.1), (x - 0.7, y), arrowstyle="-|>", mutation_scale=10, color="0.45",
                                     lw=0.9, ls=(0, (3, 3)), shrinkA=8, shrinkB=8, zorder=1))
    ax.add_patch(FancyArrowPatch((8.2, 4.3), (4.9, 1.3), arrowstyle="-|>", mutation_scale=10, color="0.45",
                                 lw=0.9, ls=(0, (3, 3)), shrinkA=10, shrinkB=14, zorder=1))
    ax.text(6.1, 6.75, r"path 2, around a padded step: $(1-m_t)\,\delta c_t$", color="#2c6fbb", fontsize=11,
            ha="center")
    ax.text(2.4, 6.3, r"path 1, through the forget gate: $\delta\tilde c_t\odot f_t$", color="#c0392b",
            fontsize=11, ha="center")
    ax.text(7.0, -0.05, "dashed: peepholes $w_{ci}, w_{cf}$ read $c_{t-1}$, $w_{co}$ reads $\\tilde c_t$ "
            "(optional); blue from $h_{t-1}$: the same skip for $h$ (B9)", fontsize=9.5, color="0.3",
            ha="center")
    fig.tight_layout()
    fig.savefig(out, format="svg")
    return out


if __name__ == "__main__":
    print(main())
