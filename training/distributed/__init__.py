"""Scale-out on Ray (optional: ``pip install 'quadgain[ray]'``).

:mod:`~training.distributed.shards` cuts batch work (labels, study flights) into Ray tasks whose
results stream into resumable shard folders; it imports Ray only on the ``--ray`` paths.
:mod:`~training.distributed.rllib_ppo` is PPO on RLlib with the GainTransformer as the actor (it
imports Ray when imported).
"""
