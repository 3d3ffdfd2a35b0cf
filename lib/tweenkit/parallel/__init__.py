"""The batch runner every command uses alike: in this process, in local worker processes, or on Dask."""
