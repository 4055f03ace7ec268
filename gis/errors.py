"""Domain errors of :mod:`gis`.

Every error here is a subclass of :class:`ValueError` or :class:`LookupError`, so the CLI
prints it as one line and the API turns it into a 4xx problem response (see
``app/errors.py``). Messages name the offending input, the measured quantity and the region,
so a user can act on them.
"""

from __future__ import annotations


class GisError(Exception):
    """Base class of every :mod:`gis` domain error."""


class UnknownRegionError(GisError, LookupError):
    """A region name that is not in the bundled catalogue."""

    def __str__(self) -> str:  # LookupError would quote the message like a key
        return str(self.args[0]) if self.args else ""


class RegionDataError(GisError, ValueError):
    """A region file (``region.toml``, road file or DEM) is missing or malformed."""


class OsmReadError(GisError, ValueError):
    """An OpenStreetMap file could not be read or holds no drivable road."""


class OutsideRegionError(GisError, ValueError):
    """A point lies outside the region's bounds."""


class SnapDistanceError(GisError, ValueError):
    """A point lies farther from the road graph than the maximum snap distance."""


class NoRouteError(GisError, LookupError):
    """No path exists between the snapped origin and destination."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class DemCoverageError(GisError, ValueError):
    """Elevation was asked for where the DEM has no data (outside it, voids, or no DEM)."""


class BadCostError(GisError, ValueError):
    """An unknown cost name or a malformed per-edge cost array."""


class DisconnectedRoadError(SnapDistanceError):
    """A point lies on a road that is not connected to the region's road network."""


class SameEndpointsError(GisError, ValueError):
    """Origin and destination are the same point of the road network."""
