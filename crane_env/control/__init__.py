"""Open-loop control plans shared by the baselines, the optimal-control reference and the
manoeuvre-level environment: rest-to-rest rate plans and input shapers (:mod:`.planning`) and the
five-number slewing manoeuvre family (:mod:`.manoeuvre`)."""
