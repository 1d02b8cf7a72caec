"""Identification: the linear parameterization ``Y_r theta`` and its base (identifiable) parameters.

Stages, one module each: :mod:`.columns` (physical parameters and their bounds) ->
:mod:`.independent` (sampled regressor, independent columns) -> :mod:`.regroup` (exact ``beta``) ->
:mod:`.bounds` (base parameters, bounds, gains) -> :mod:`.verify` (grouping and Property III);
:mod:`.regressor` holds the data types and the numeric and symbolic ``Y_r``;
:func:`~.parameterization.parameterize` runs them.
"""
