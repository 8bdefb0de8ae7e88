"""armgen.runtime — what runs, grouped by concern:

- :mod:`armgen.runtime.api` — the library behind ``import armgen``: robots and studies as objects, simulations,
  Table 1, generation, export, checks and sweeps;
- :mod:`armgen.runtime.cli` — the ``armgen`` command line, a thin layer over the API (one ``cmd_*`` module per
  command);
- :mod:`armgen.runtime.sampled` — sampled-data runs: the discrete law at t_k = kH on the continuous plant, the plant's
  step across a sample, the measurement model and export verification;
- :mod:`armgen.runtime.sweep` — parameter sweeps on Dask: sweep files, axes, points, runs and reports;
- here: compiled functions and the build cache (:mod:`~armgen.runtime.compiled`, :mod:`~armgen.runtime.loop_cache`),
  CVODES integration (:mod:`~armgen.runtime.simulate`), running a study's schemes (:mod:`~armgen.runtime.study_run`),
  metrics, result files, figures and signals.
"""
