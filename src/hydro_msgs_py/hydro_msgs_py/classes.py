"""The semantic class table shared by the simulator, the sensors and the policy.

Class ids are the pixel values of the mono8 images on ``/camera/semantic`` and
``/bev/semantic``. A real robot's segmentation network must be remapped onto these ids.
New classes are appended; existing ids are never renumbered. 'crosswalk' is a crosswalk
pedestrians may enter now (walk signal or unsignalized), 'crosswalk_closed' one whose
pedestrian signal is red (don't walk).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SemanticClass:
    """One row of the class table: id, name and an RGB colour for pictures."""

    id: int
    name: str
    rgb: tuple[int, int, int]


CLASSES: tuple[SemanticClass, ...] = (
    SemanticClass(0, 'unknown', (0, 0, 0)),
    SemanticClass(1, 'road', (128, 64, 128)),
    SemanticClass(2, 'sidewalk', (244, 35, 232)),
    SemanticClass(3, 'crosswalk', (255, 255, 255)),
    SemanticClass(4, 'building', (70, 70, 70)),
    SemanticClass(5, 'obstacle', (190, 153, 153)),
    SemanticClass(6, 'vehicle', (0, 0, 142)),
    SemanticClass(7, 'pedestrian', (220, 20, 60)),
    SemanticClass(8, 'agent', (255, 200, 0)),
    SemanticClass(9, 'goal', (0, 255, 0)),
    SemanticClass(10, 'sky', (70, 130, 180)),
    SemanticClass(11, 'vegetation', (107, 142, 35)),
    SemanticClass(12, 'crosswalk_closed', (255, 96, 96)),
)

NUM_CLASSES: int = len(CLASSES)
#: the class names in id order: what an encoder file records and must match
CLASS_NAMES: tuple[str, ...] = tuple(c.name for c in CLASSES)
CLASS_ID: dict[str, int] = {c.name: c.id for c in CLASSES}
#: classes of a robot-centred BEV map a robot may stand on (the rest block it: kerbs and road,
#: buildings, obstacles, vehicles, off the map): the walkable ground, and what is painted on it
BEV_FREE_CLASSES: tuple[str, ...] = ('sidewalk', 'crosswalk', 'pedestrian', 'agent', 'goal')
CLASS_NAME: dict[int, str] = {c.id: c.name for c in CLASSES}

#: (NUM_CLASSES, 3) uint8 colour lookup table, indexed by class id.
PALETTE: np.ndarray = np.array([c.rgb for c in CLASSES], dtype=np.uint8)
PALETTE.setflags(write=False)


def class_id(name: str) -> int:
    """Return the id of a class by name; raise ValueError naming the known classes."""
    try:
        return CLASS_ID[name]
    except KeyError:
        raise ValueError(
            f'unknown semantic class {name!r}; known classes: {", ".join(CLASS_ID)}'
        ) from None


def validate_labels(labels: np.ndarray, what: str = 'label image') -> np.ndarray:
    """Check that ``labels`` is a uint8 array of known class ids and return it.

    Raises ValueError naming the offending dtype or the unknown ids.
    """
    labels = np.asarray(labels)
    if labels.dtype != np.uint8:
        raise ValueError(f'{what}: expected dtype uint8 class ids, got {labels.dtype}')
    if labels.size and int(labels.max()) >= NUM_CLASSES:
        bad = np.unique(labels[labels >= NUM_CLASSES])
        raise ValueError(
            f'{what}: unknown class id(s) {bad.tolist()}; valid ids are 0..{NUM_CLASSES - 1}'
        )
    return labels


def colorize(labels: np.ndarray) -> np.ndarray:
    """Map a class-id image (H, W) to an RGB image (H, W, 3) with the class palette."""
    return PALETTE[validate_labels(labels)]


def bev_free(labels: np.ndarray) -> np.ndarray:
    """Bool array of ``labels``' shape: the pixels of ``BEV_FREE_CLASSES``."""
    return np.isin(labels, [CLASS_ID[c] for c in BEV_FREE_CLASSES])


#: what a class newer than a consumer's table reads as there (an encoder trained on the first
#: N classes sees the walk signal's closed crosswalk as a crosswalk)
CLASS_FALLBACK: dict[str, str] = {'crosswalk_closed': 'crosswalk'}


_FALLBACK_TABLE = np.arange(NUM_CLASSES, dtype=np.uint8)  # id -> its CLASS_FALLBACK's id
for _new, _old in CLASS_FALLBACK.items():
    _FALLBACK_TABLE[CLASS_ID[_new]] = CLASS_ID[_old]


def within_classes(labels: np.ndarray, num_classes: int) -> np.ndarray:
    """``labels`` with every id >= ``num_classes`` replaced by its ``CLASS_FALLBACK`` (the
    same array when none is that high); ValueError for an id that has no fallback below."""
    if not labels.size or int(labels.max()) < num_classes:
        return labels
    out = _FALLBACK_TABLE[labels]
    if int(out.max()) >= num_classes:
        bad = sorted(CLASS_NAME[int(i)] for i in np.unique(labels[out >= num_classes]))
        raise ValueError(f'class(es) {bad} have no fallback within the first {num_classes} '
                         'classes')
    return out
