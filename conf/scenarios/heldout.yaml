# The project's own held-out flights: 30 from level flight with two setpoints (the second at 10 s)
# and 30 from Table I upsets with three, 20 s each, roll within ±30°, every pitch/airspeed pair
# holdable by the X8 with 2° to spare. Drawn once from a seed used nowhere else by
# `python -m fwexp.eval.heldout` into heldout.json; never trained, tuned or selected on.
name: heldout            # label in metrics.json and the report
generator: file          # fwexp.eval.scenarios.GENERATORS: the flights of a JSON file beside this one
purpose: test            # test: report tables | tuning: the PID tuner only
file: heldout.json       # relative to conf/scenarios/
