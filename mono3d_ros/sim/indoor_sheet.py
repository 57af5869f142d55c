"""Contact sheet of the indoor world: one frame per motion with keypoints, mask, depth, semantics, deformation.

``python -m mono3d_ros.sim.indoor_sheet docs/sim_indoor_contact.png`` (about a minute on 2 cores).
"""
from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mono3d_ros.labels import INDOOR_CLASSES, INDOOR_PALETTE, colorize  # noqa: E402
from mono3d_ros.sim.indoor_config import CameraConfig, MotionConfig, RoomConfig, SequenceConfig  # noqa: E402
from mono3d_ros.sim.indoor_sequence import IndoorFrame, IndoorSequence, generate  # noqa: E402
from msg_adapters.keypoint_layouts import COCO17  # noqa: E402

_BONES = [("left_shoulder", "right_shoulder"), ("left_hip", "right_hip"), ("left_shoulder", "left_hip"),
          ("right_shoulder", "right_hip"), ("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist"),
          ("right_shoulder", "right_elbow"), ("right_elbow", "right_wrist"), ("left_hip", "left_knee"),
          ("left_knee", "left_ankle"), ("right_hip", "right_knee"), ("right_knee", "right_ankle"),
          ("nose", "left_eye"), ("nose", "right_eye"), ("left_eye", "left_ear"), ("right_eye", "right_ear")]

# (title, configuration, frame to show: fraction of the sequence)
SHOWN: tuple[tuple[str, SequenceConfig, float], ...] = (
    ("sit on the sofa (room 0)", SequenceConfig(seed=3, room=RoomConfig(room=0),
                                               motion=MotionConfig(motion="sit", frames=20)), 1.0),
    ("lie on the bed (room 1)", SequenceConfig(seed=4, room=RoomConfig(room=1),
                                              motion=MotionConfig(motion="lie", frames=20)), 1.0),
    ("sit on the beanbag (room 2)", SequenceConfig(seed=5, room=RoomConfig(room=2),
                                                  motion=MotionConfig(motion="sit", target="beanbag", frames=20)),
     1.0),
    ("lean on the table + walker (room 3)", SequenceConfig(seed=6, people=2, room=RoomConfig(room=3),
                                                          motion=MotionConfig(motion="lean", frames=20)), 0.8),
)


def _keypoint_panel(ax, frame: IndoorFrame) -> None:
    ax.imshow(frame.rgb)
    index = {name: i for i, name in enumerate(COCO17)}
    for person in frame.coco17:
        for a, b in _BONES:
            pa, pb = person[index[a]], person[index[b]]
            if pa[2] > 0 and pb[2] > 0:
                ax.plot([pa[0], pb[0]], [pa[1], pb[1]], color="yellow", lw=1)
        seen = person[:, 2] > 0
        ax.scatter(person[seen, 0], person[seen, 1], c=person[seen, 2], cmap="RdYlGn", vmin=0.2, vmax=1.0, s=9,
                   edgecolors="black", linewidths=0.3)


def _deformation_panel(ax, seq: IndoorSequence, frame: IndoorFrame) -> None:
    """Side view (camera x-z plane turned to room y-z) of the body and the deformed soft furniture near it."""
    rest = seq.scene_in_camera()
    body = frame.people[0].vertices
    lo, hi = body.min(axis=0) - 0.4, body.max(axis=0) + 0.4
    near = np.all((rest >= lo) & (rest <= hi), axis=1) & seq.scene.deformable_mask
    moved = np.linalg.norm(frame.scene_vertices - rest, axis=1)
    pts = frame.scene_vertices[near]
    ax.scatter(pts[:, 2], -pts[:, 1], c=moved[near] * 100, cmap="viridis", vmin=0, vmax=8, s=0.3)
    ax.scatter(body[::3, 2], -body[::3, 1], c="tab:red", s=0.15, alpha=0.4)
    contact = body[frame.people[0].contact]
    ax.scatter(contact[:, 2], -contact[:, 1], c="white", edgecolors="black", linewidths=0.2, s=3)
    ax.set_aspect("equal")
    ax.set_xlabel("camera z (m)")
    ax.set_ylabel("-camera y (m)")


def write_contact_sheet(path: Path, width: int = 424, height: int = 240) -> None:
    """Render the :data:`SHOWN` frames at ``width`` x ``height`` into a PNG at ``path``."""
    rows = len(SHOWN)
    fig, axes = plt.subplots(rows, 5, figsize=(25, 3.4 * rows), gridspec_kw={"width_ratios": [1, 1, 1, 1, 0.9]})
    for row, (title, cfg, when) in enumerate(SHOWN):
        seq = generate(replace(cfg, camera=CameraConfig(width=width, height=height)))
        index = int(round(when * (seq.num_frames - 1)))
        frame = next(seq.frames([index]))
        _keypoint_panel(axes[row, 0], frame)
        axes[row, 0].set_title(f"{title}: RGB + COCO-17 keypoints (colour = score)", fontsize=9)
        overlay = frame.rgb.copy()
        overlay[frame.mask > 0] = (0.4 * overlay[frame.mask > 0] + 0.6 * np.array([255, 0, 255])).astype(np.uint8)
        axes[row, 1].imshow(overlay)
        axes[row, 1].set_title("person mask", fontsize=9)
        im = axes[row, 2].imshow(frame.depth, cmap="turbo")
        fig.colorbar(im, ax=axes[row, 2], fraction=0.03, label="z (m)")
        axes[row, 2].set_title("GT depth", fontsize=9)
        axes[row, 3].imshow(colorize(frame.semantic, INDOOR_PALETTE))
        present = [INDOOR_CLASSES[i] for i in np.unique(frame.semantic)]
        axes[row, 3].set_title("semantics: " + ", ".join(present), fontsize=8)
        _deformation_panel(axes[row, 4], seq, frame)
        axes[row, 4].set_title(f"side view: deformation (0-8 cm), contacts ({int(frame.people[0].contact.sum())})",
                               fontsize=9)
        for ax in axes[row, :4]:
            ax.set_axis_off()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=70)
    plt.close(fig)


if __name__ == "__main__":
    write_contact_sheet(Path(sys.argv[1] if len(sys.argv) > 1 else "docs/sim_indoor_contact.png"))
