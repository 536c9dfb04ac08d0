"""Parameter sweeps: a spec (TOML) of axes and a task, run on Dask into a resumable zarr store.

* :mod:`~stridemap.sweeps.spec` — the sweep spec and its validation;
* :mod:`~stridemap.sweeps.model` — the model of a spec (a name or a path), its content hash, its shipping to workers;
* :mod:`~stridemap.sweeps.specerror` — the error of a bad spec and the line it points at;
* :mod:`~stridemap.sweeps.limits` — the bounds of a sweep and the resources it needs, known from its spec;
* :mod:`~stridemap.sweeps.tasks` — the tasks a cell computes, one class each, and their registry;
* :mod:`~stridemap.sweeps.guesses` — where a fixed-point cell's Newton starts (solved neighbours,
  the repair pass, scans);
* :mod:`~stridemap.sweeps.engine` — running a spec into a store, chunk by chunk, resumably;
* :mod:`~stridemap.sweeps.cluster` — the chunks on a dask cluster, and stopping it quietly;
* :mod:`~stridemap.sweeps.atlas` — reading stability atlases out of finished stores.

Running a sweep needs the ``sweep`` extra (dask.distributed, xarray, zarr).

Example
-------
>>> from stridemap.sweeps.spec import parse_spec
>>> spec = parse_spec('''
... model = "slip"
... task = "map"
... [fixed]
... y = 1.0
... touchdown_angle_deg = 28
... [axes]
... xdot = {start = 5.0, stop = 7.0, num = 3}
... ''')
>>> spec.task, spec.shape
('map', (3,))
"""
