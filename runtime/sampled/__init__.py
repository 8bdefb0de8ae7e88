"""Sampled-data runs: the controller a board runs, at t_k = kH, in closed loop with the continuous plant. The loop
(:mod:`.loop`), the discrete law as a CasADi Function or as the exported C itself (:mod:`.law`), the plant across one
sample under a held torque (:mod:`.plant_step`), how a run samples (:mod:`.sampling`), what the controller measures
(:mod:`.measurement`) and the verification of every export in this loop (:mod:`.verify_export`)."""
