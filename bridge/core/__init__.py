"""The bottom layer: the types every other layer passes around, and nothing above them.

Load frames and estimates (``frames``), poses and geometry, the sensor map, the calibration,
errors, translations, atomic files, paths and logging. Modules here import only each other and
the standard library (docs/architecture.md).
"""
