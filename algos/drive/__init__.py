"""The PPO family for multi-agent driving: ``ippo``, ``ippo-shaped``, ``copo``, ``nepo``
(thesis chapter 6), on the world-free core in ``algos`` (ppo, gae, policy, copo, nepo,
mine).

One update, top to bottom (``train._one_update``):

1. **collect**: ``pool.WorkerPool`` sends the shared policy's weights to W rollout
   processes; each ``workers.Collector`` steps its ``DrivingEnv`` for ``batch / W``
   agent-steps and returns a ``workers.Fragment`` (observations, actions, log-probs,
   values, ego / neighbourhood / global rewards, terminations and truncations with the
   bootstrap values, finished episodes' records, NePO's (o, a, SA_j) pairs).
2. **advantages**: ``batch.build_batch`` merges the fragments, orders them per agent and
   runs GAE per critic head (``algos.gae``); CoPO combines ego and neighbourhood
   advantages with each agent's LCF (``algos.copo``).
3. **update**: ``train.Trainer.learn``: NePO first trains MINE and adds the
   cross-empowerment term (``algos.nepo``), then ``algos.ppo.ppo_update`` (epochs ×
   minibatches), then CoPO's LCF meta-gradient step.
4. **log**: episodes.csv (training episodes), progress.csv, TensorBoard, latest.pt and
   snapshots (``checkpoints/snapshots/``, for a validation-picked checkpoint at eval).

Modules: ``workers`` (the collector in a rollout process), ``pool`` (the processes),
``batch``, ``train`` (``oih drive train``), ``eval`` (``oih drive eval``), ``rollout``
(``oih drive rollout`` with the reference policies ``random`` and ``sumo``), ``bench``
(``oih bench train --world drive``).
"""
