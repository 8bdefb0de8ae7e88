"""Parameter sweeps on Dask distributed (``armgen sweep``): sweep files and their runs (:mod:`.file`), the quantities
a sweep may vary (:mod:`.axes`), a point's parameter vector and initial state (:mod:`.params`), running the points
on a local or remote cluster with resumable Parquet parts (:mod:`.run`), their evaluation and reports
(:mod:`.report`), and the best point written as a study file (:mod:`.study_writer`)."""
