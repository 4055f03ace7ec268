"""Research code beside the library: the thesis's studies, run as grids of simulation points.

The library (:mod:`simcore`, :mod:`gis`) models a trip; this package *uses* it to reproduce
the thesis's chapter 4 and to sweep parameters, and the library never imports it.

* :mod:`research.points` -- one run point (a parameter dict) → one row of results, with
  per-process caches; ``phev-planner sweep`` runs lists of them.
* :mod:`research.studies` -- the studies (battery size, gain sweep, horizon sweep,
  charge-depletion comparison, prediction noise, recorded traces): their points, their
  analyses and the thesis's reference numbers.
* :mod:`research.figures`, :mod:`research.report` -- the figures and ``REPRODUCTION.md`` of
  ``phev-planner reproduce``.
"""
