"""Open-loop control plans shared by the baselines, the optimal-control references and the
manoeuvre-level environment: rest-to-rest rate plans and input shapers (:mod:`.planning`), the
six-number slewing manoeuvre family (:mod:`.manoeuvre`), free-form rate plans (:mod:`.freeform`) and
flying plans on a batch of cranes (:mod:`.flight`)."""
