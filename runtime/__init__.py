"""armgen.runtime — what runs a simulation: compiled functions, CVODES integration, trajectories,
disturbances, metrics, result files, figures and the command line."""
