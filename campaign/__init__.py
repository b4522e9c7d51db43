"""Campaigns: many seeded flights of the whole stack on a Dask cluster, one results table (``campaign``)."""
