"""The A3C family for object-goal navigation: ``random``, ``a3c``, ``a3c-graph``, ``gve``,
``savn``, ``savn-gve``, ``foresi``, ``savn-foresi`` (thesis chapters 4 and 5), and ForeSI's
ablations ``foresi-att``, ``foresi-rnd``, ``foresi-int`` (table 5.3).

One update, top to bottom (``train.train`` → ``train.Learner``, W learner processes, each a
``train.RankActor``):

1. **collect**: each process steps its ``vecenv.VecNavEnv`` (tens of cached envs) for
   ``rollout`` steps with one batched forward per step (``collect.collect``,
   ``acting.Agent``); SAVN's envs adapt their acting weights every few steps as per-env
   low-rank updates (``savn.Deltas``).
2. **advantages and loss**: ``losses.a2c_loss``: GAE(τ) over the rollout and the A3C loss
   (policy + value − entropy, weights in ``config.A3CParams``); ForeSI's critic attends
   over the episode (``foresi``); ``ppo`` for ``--algorithm ppo``.
3. **update**: the processes' gradients averaged in rank order (``train.GradSync``),
   clipped, one Adam step on the shared parameters. ForeSI trains its sub-goal generator
   when the buffer of successful sub-goals is full (Algorithm 1,
   ``foresi.train_generator``).
4. **log**: every episode's statistics reach rank 0 (``train._account``): progress.csv,
   TensorBoard, validation (``eval.evaluate_model``) → best.pt, latest.pt.

Modules: ``config`` (run configs, hyper-parameters), ``model`` (``NavNet``: encoder
features + target embedding → LSTM → actor and critic, with each method's parts),
``graph`` (GCN prior and GVE head), ``savn`` (learned loss, batched inner steps),
``foresi`` (sub-goal generator, attention critic, noise schedule), ``vecenv``, ``acting``,
``collect``, ``losses``, ``ppo``, ``episode`` (an episode's outcome, the random baseline),
``train`` (``oih nav train``), ``eval`` (``oih nav eval``, value error), ``bench``
(``oih bench train --world nav``).
"""
