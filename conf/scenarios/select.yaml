# Flights to choose variants on: drawn as heldout's are (30 from level flight with two setpoints,
# 30 from Table I upsets with three, 20 s, roll within ±30°, holdable pitch/airspeed pairs), from a
# seed of their own, by `python -m fwexp.eval.heldout --select` into select.json. Select here,
# then confirm on heldout, which nothing is chosen on.
name: select             # label in metrics.json and the report
generator: file          # fwexp.eval.scenarios.GENERATORS: the flights of a JSON file beside this one
purpose: tuning          # tuning: chosen on, so the report's tables leave it out
file: select.json        # relative to conf/scenarios/
wind_salt: 1             # flight i flies air of its own, not heldout's flight i's (fwexp.eval.rollout.wind_seed)
