"""Lighting presets: the sun's position from the time of day and the site's latitude.

The paper lit its simulation as noon in early summer at Penn State (40.8 degrees N). The presets
use that latitude and day, at three solar times, plus an overcast sky without direct sun. The
world frame's +Y is taken as north (IFC project north; true north is ignored).

Pure numpy: the render worker turns a :class:`Lighting` into Blender lights.
"""

from dataclasses import dataclass

import numpy as np

from workface.errors import WorkfaceError

#: Penn State, University Park.
LATITUDE_DEGREES = 40.8
#: Early summer: 15 June.
DAY_OF_YEAR = 166


@dataclass(frozen=True)
class Lighting:
    """What the render worker needs to light the scene.

    Attributes
    ----------
    name : str
    sun_direction : (3,) float64 or None
        Unit vector from the scene towards the sun, world frame; None for no direct sun.
    sun_strength : float
        Irradiance of the sun lamp (Blender W/m^2).
    sun_color : (3,) float64
        Linear RGB of the sun.
    sky_color : (3,) float64
        Linear RGB of the uniform sky.
    sky_strength : float
    """

    name: str
    sun_direction: np.ndarray | None
    sun_strength: float
    sun_color: tuple[float, float, float]
    sky_color: tuple[float, float, float]
    sky_strength: float

    def to_json(self) -> dict:
        return {
            "name": self.name,
            "sun_direction": None if self.sun_direction is None else np.asarray(self.sun_direction).tolist(),
            "sun_strength": self.sun_strength,
            "sun_color": list(self.sun_color),
            "sky_color": list(self.sky_color),
            "sky_strength": self.sky_strength,
        }


def solar_position(solar_hour: float, latitude_degrees: float = LATITUDE_DEGREES,
                   day_of_year: int = DAY_OF_YEAR) -> tuple[float, float]:
    """Sun elevation and azimuth, in degrees, at local solar time ``solar_hour``.

    Uses Cooper's declination and the standard hour-angle formulas (accurate to about a degree,
    plenty for shading). Azimuth is measured clockwise from north (90 = east, 180 = south).
    """
    latitude = np.radians(latitude_degrees)
    declination = np.radians(23.44) * np.sin(2.0 * np.pi * (284 + day_of_year) / 365.0)
    hour_angle = np.radians(15.0 * (solar_hour - 12.0))
    sin_elevation = (np.sin(latitude) * np.sin(declination)
                     + np.cos(latitude) * np.cos(declination) * np.cos(hour_angle))
    elevation = np.arcsin(np.clip(sin_elevation, -1.0, 1.0))
    # Azimuth from the south-referenced formula, turned to north-clockwise.
    azimuth_from_south = np.arctan2(np.sin(hour_angle),
                                    np.cos(hour_angle) * np.sin(latitude) - np.tan(declination) * np.cos(latitude))
    return float(np.degrees(elevation)), float((np.degrees(azimuth_from_south) + 180.0) % 360.0)


def sun_direction(elevation_degrees: float, azimuth_degrees: float) -> np.ndarray:
    """``(3,) float64`` unit vector towards the sun, world frame (+Y north, +X east, +Z up)."""
    elevation, azimuth = np.radians(elevation_degrees), np.radians(azimuth_degrees)
    return np.array([np.cos(elevation) * np.sin(azimuth), np.cos(elevation) * np.cos(azimuth), np.sin(elevation)])


#: Solar time of each sunny preset.
PRESET_HOURS = {"morning": 8.5, "noon": 12.0, "evening": 17.5}
LIGHTING_PRESETS = (*PRESET_HOURS, "overcast")


def lighting_preset(name: str) -> Lighting:
    """The :class:`Lighting` of ``morning``, ``noon``, ``evening`` or ``overcast``."""
    if name == "overcast":
        return Lighting(name, None, 0.0, (1.0, 1.0, 1.0), (0.85, 0.87, 0.9), 1.3)
    if name not in PRESET_HOURS:
        raise WorkfaceError(f"unknown lighting preset {name!r}; choose from {', '.join(LIGHTING_PRESETS)}")
    elevation, azimuth = solar_position(PRESET_HOURS[name])
    # Low sun is weaker and warmer (longer path through the atmosphere).
    warmth = 1.0 - np.sin(np.radians(elevation))
    sun_color = (1.0, 1.0 - 0.15 * warmth, 1.0 - 0.35 * warmth)
    return Lighting(name, sun_direction(elevation, azimuth), 1.6 + 1.2 * np.sin(np.radians(elevation)),
                    sun_color, (0.55, 0.7, 1.0), 0.35)
