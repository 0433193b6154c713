"""The networks a policy is made of, below both training (``fwexp.rl``) and flying
(``fwexp.controllers``): how a ``conf/policy`` mapping builds one (:mod:`~fwexp.nets.policies`),
its deterministic actor as a torch module for export (:mod:`~fwexp.nets.actor`) and as numpy
for flying (:mod:`~fwexp.nets.numpy_actor`)."""
