"""Texture palettes of the driving world (linear RGB base colours): one per domain, to shift appearance."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

Colour = tuple[float, float, float]


@dataclass(frozen=True)
class Palette:
    asphalt: Colour
    marking: Colour
    sidewalk: Colour
    grass: Colour
    foliage: tuple[Colour, ...]
    bark: Colour
    facades: tuple[Colour, ...]
    brick_share: float
    car_paints: tuple[Colour, ...]
    clothes: tuple[Colour, ...]
    skins: tuple[Colour, ...] = ((0.6, 0.4, 0.3), (0.45, 0.28, 0.18), (0.25, 0.15, 0.1), (0.7, 0.5, 0.4))

    def pick(self, rng: np.random.Generator, options: tuple[Colour, ...], jitter: float = 0.08) -> Colour:
        """One of ``options`` with a small random brightness change."""
        base = np.asarray(options[rng.integers(len(options))])
        return tuple(np.clip(base * (1 + rng.uniform(-jitter, jitter)), 0, 1))


PALETTES: dict[str, Palette] = {
    "european": Palette(
        asphalt=(0.09, 0.09, 0.095), marking=(0.8, 0.8, 0.78), sidewalk=(0.35, 0.33, 0.3), grass=(0.12, 0.25, 0.06),
        foliage=((0.06, 0.16, 0.04), (0.09, 0.2, 0.05), (0.05, 0.12, 0.05)), bark=(0.15, 0.1, 0.07),
        facades=((0.7, 0.62, 0.5), (0.75, 0.72, 0.66), (0.6, 0.45, 0.3), (0.55, 0.55, 0.55), (0.7, 0.55, 0.4)),
        brick_share=0.25,
        car_paints=((0.6, 0.6, 0.62), (0.05, 0.05, 0.06), (0.75, 0.75, 0.75), (0.4, 0.05, 0.04), (0.08, 0.15, 0.35),
                    (0.3, 0.3, 0.32)),
        clothes=((0.05, 0.05, 0.08), (0.3, 0.3, 0.35), (0.1, 0.15, 0.35), (0.5, 0.1, 0.1), (0.6, 0.55, 0.45)),
    ),
    "american": Palette(
        asphalt=(0.16, 0.155, 0.15), marking=(0.75, 0.65, 0.2), sidewalk=(0.5, 0.48, 0.44), grass=(0.2, 0.3, 0.08),
        foliage=((0.12, 0.22, 0.05), (0.16, 0.26, 0.08)), bark=(0.22, 0.16, 0.1),
        facades=((0.45, 0.2, 0.12), (0.8, 0.78, 0.7), (0.35, 0.35, 0.38), (0.6, 0.5, 0.35)),
        brick_share=0.5,
        car_paints=((0.8, 0.8, 0.8), (0.05, 0.05, 0.05), (0.5, 0.02, 0.02), (0.55, 0.55, 0.5), (0.1, 0.25, 0.15),
                    (0.7, 0.6, 0.1)),
        clothes=((0.2, 0.2, 0.4), (0.7, 0.7, 0.7), (0.5, 0.3, 0.1), (0.1, 0.3, 0.1)),
    ),
    "sunbelt": Palette(
        asphalt=(0.2, 0.19, 0.18), marking=(0.85, 0.85, 0.8), sidewalk=(0.62, 0.58, 0.5), grass=(0.32, 0.3, 0.12),
        foliage=((0.2, 0.25, 0.08), (0.12, 0.2, 0.07)), bark=(0.3, 0.22, 0.15),
        facades=((0.85, 0.75, 0.6), (0.9, 0.85, 0.75), (0.75, 0.55, 0.4), (0.6, 0.65, 0.7)),
        brick_share=0.05,
        car_paints=((0.85, 0.85, 0.85), (0.7, 0.7, 0.72), (0.1, 0.1, 0.1), (0.2, 0.3, 0.5), (0.6, 0.15, 0.1)),
        clothes=((0.8, 0.8, 0.75), (0.2, 0.4, 0.6), (0.6, 0.2, 0.3), (0.1, 0.1, 0.1)),
    ),
}
