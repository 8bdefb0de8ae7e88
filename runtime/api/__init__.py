"""The library that ``import armgen`` exposes (the facade in ``armgen/__init__.py`` imports from here lazily):
robots and studies as objects to evaluate, simulate and vary (:mod:`.robot_model`, :mod:`.study_model`), one
scheme's run (:mod:`.simulation`), Table 1 (:mod:`.table1`), generating C (:mod:`.generation`), exporting a
controller for a board (:mod:`.exporting`), checking input files (:mod:`.checking`) and sweeps (:mod:`.sweeping`).
Everything the command line does is here; bad input raises :class:`armgen.InputError` naming the argument."""
