"""From CasADi Functions to files (``armgen.derive.codegen``): what goes into a generated folder
(:mod:`.function_sets`), the folder itself with its build files, loader and manifest (:mod:`.folder`), the drift
comparison of two folders (:mod:`.drift`), the named layouts of parameter vectors (:mod:`.layout`), a small C
emitter in double or float (:mod:`.cemit`), the self-contained C99 export for a board (:mod:`.export`), output paths
checked before anything is computed (:mod:`.outpaths`), and writes into user folders that touch only armgen's own
files, atomically (:mod:`.outfolder`)."""
